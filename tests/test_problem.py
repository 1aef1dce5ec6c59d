import math

import numpy as np
import pytest

from _lqr_reference import dare, double_integrator_step, lqr_path_cost, polyline_points
from _planning_world import checker, problem, space
from ompl_lqr.errors import InputError
from ompl_lqr.planning.problem import PlanningProblem


def test_start_or_goal_in_collision_is_a_typed_error():
    with pytest.raises(InputError, match="start"):
        PlanningProblem(space(), checker(), [1.0, 1.0, 0, 0], [2, 2, 0, 0])
    with pytest.raises(InputError, match="goal"):
        PlanningProblem(space(), checker(), [0, 0, 0, 0], [1.1, 0.9, 0, 0])


def test_goal_region_distances_match_an_independent_computation():
    """Euclidean metric: the plain distance to the goal; "lqr" metric: sqrt(1/2 dx'S dx), S from
    scipy's DARE on the double integrator written out. OMPL's own isSatisfied (distanceGoal against
    the threshold, in C++) agrees with both, and so does the vectorised form the planner uses."""
    goal = np.array([2.0, 2.0, 0.0, 0.0])
    X = np.array([[2, 2, 0, 0], [2.03, 2, 0, 0], [2.0, 2.02, 0.04, 0], [2.2, 2, 0, 0], [2, 2, 0, 0.3]], float)
    euclid = [math.dist(x, goal) for x in X]
    sp = space()
    S, _ = dare(*double_integrator_step(2, sp.dt), sp.Q, sp.R)
    lqr = [math.sqrt(0.5 * (x - goal) @ S @ (x - goal)) for x in X]
    for metric, ref in (("euclidean", euclid), ("lqr", lqr)):
        pr = PlanningProblem(space(), checker(), [0, 0, 0, 0], goal, goal_tolerance=0.05, goal_metric=metric)
        region = pr.goal_region
        sat, dist = region.distances(X)
        np.testing.assert_allclose(dist, ref, rtol=1e-9, atol=1e-12)
        assert sat.tolist() == [d <= 0.05 for d in ref]
        for x, d in zip(X, ref):
            st = pr.space.new_state(pr.si, x)
            assert region.distanceGoal(st) == pytest.approx(d, rel=1e-9, abs=1e-12)
            assert region.isSatisfied(st) == (d <= 0.05)
    assert [e <= 0.05 for e in euclid] != [d <= 0.05 for d in lqr]   # the two metrics do differ here


def test_solve_result_fields():
    pr = problem()
    res = pr.solve("rrtconnect", time=0.5)
    assert res.exact and res.solved and res.tree_size > 0 and res.planning_time > 0
    assert res.trajectory is None and np.isfinite(res.cost)
    # the path: from the start, ends inside the goal tolerance, every segment clear of the ball
    np.testing.assert_allclose(res.states[0], pr.start)
    assert math.dist(res.states[-1], pr.goal) <= 0.05
    pts = polyline_points(res.states[:, :2], 1e-3)
    assert np.min(np.linalg.norm(pts - [1.0, 1.0], axis=1)) >= 0.4
    # the cost: the edge-by-edge LQR cost-to-go with scipy's S (one S: the model is linear)
    S, _ = dare(*double_integrator_step(2, pr.space.dt), pr.space.Q, pr.space.R)
    assert res.cost == pytest.approx(lqr_path_cost(res.states, lambda b: S), rel=1e-8)


def test_from_scene_builds_the_base_problem(astrobee):
    """Start, goal and bounds are the scene file's (read here with plain yaml), and the keep-outs keep
    the robot's 0.25 m ball off every part and the printer: a point closer than that to a physical
    spheroid (distance bounded from above by a dense sampling of its surface) or to the 0.5 m box is
    in collision, and a point clearly farther (by 5 cm) from everything is free."""
    import yaml
    from pathlib import Path
    from ompl_lqr.scene import Scene

    doc = yaml.safe_load(open(Path(__file__).resolve().parents[1] / "data" / "scenes" / "printer_to_site.yaml"))
    pr = PlanningProblem.from_scene(Scene.load("printer_to_site"), astrobee)
    assert pr.space.nx == 12 and pr.space.is_fast
    assert pr.checker.resolution < pr.checker.smallest
    for pose, x in ((doc["start"], pr.start), (doc["goal"], pr.goal)):
        np.testing.assert_allclose(x, np.r_[pose["position"], pose["attitude"], np.zeros(6)])
    b = doc["bounds"]
    np.testing.assert_allclose(pr.space.low, np.r_[b["position"]["low"], b["attitude"]["low"],
                                                   [-b["velocity"]] * 3, [-b["attitude_rate"]] * 3])
    np.testing.assert_allclose(pr.space.high, np.r_[b["position"]["high"], b["attitude"]["high"],
                                                    [b["velocity"]] * 3, [b["attitude_rate"]] * 3])
    assert pr.goal_region.getThreshold() == doc["goal"]["tolerance"]

    radius = doc["robot_radius"]
    rng = np.random.default_rng(0)
    P = rng.uniform([1.2, -0.7, -0.5], [2.8, 0.9, 0.9], size=(1500, 3))
    P = np.vstack([P, rng.uniform([-0.7, -0.7, -0.7], [0.7, 0.7, 0.7], size=(500, 3))])
    th, ph = np.meshgrid(np.linspace(0, 2 * np.pi, 96, endpoint=False), np.linspace(0, np.pi, 48))
    unit = np.stack([np.cos(th) * np.sin(ph), np.sin(th) * np.sin(ph), np.cos(ph)], -1).reshape(-1, 3)
    # distance to the nearest part, bounded: the spheroid lies between the balls of its smallest and
    # largest semi-axis; near it, the sampled surface bounds it from above (and, less 1 cm, below)
    upper = np.full(len(P), np.inf)
    lower = np.full(len(P), np.inf)
    for e in doc["obstacles"]["ellipsoids"]:
        c, a = np.array(e["center"]), np.array(e["semi_axes"])
        r = np.linalg.norm(P - c, axis=1)
        hi, lo = r - a.min(), r - a.max()
        close = r < 0.5
        d = np.min(np.linalg.norm(P[close, None, :] - (c + unit * a)[None], axis=2), axis=1)
        inside = np.sum(((P[close] - c) / a) ** 2, axis=1) < 1.0
        hi[close] = np.where(inside, -1.0, d)
        lo[close] = np.where(inside, -1.0, d - 0.01)
        upper, lower = np.minimum(upper, hi), np.minimum(lower, lo)
    half = 0.5 * np.array(doc["obstacles"]["meshes"][0]["box"])
    box = np.linalg.norm(np.maximum(np.abs(P) - half, 0.0), axis=1)     # exact outside the box
    box = np.where(np.all(np.abs(P) < half, axis=1), -1.0, box)
    free = pr.checker.points_free(P)
    near = (upper < radius) | (box < radius)
    far = (lower > radius + 0.05) & (box > radius + 0.05)
    assert near.sum() > 300 and far.sum() > 300
    assert not free[near].any()
    assert free[far].all()


def test_long_leg_with_a_quarter_turn_solves_exactly():
    """A 2.5 m leg with a pi/2 yaw turn (printer_to_site's keep-outs): LQR-RRT* (shipped config,
    seeded) finds an exact solution within a 5 s cap, ends at the turned attitude and its
    trajectory flown on the nonlinear model is collision-free."""
    import yaml
    from ompl_lqr.scene import Scene
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    doc = yaml.safe_load(open(root / "data" / "scenes" / "printer_to_site.yaml"))
    doc["goal"]["position"] = [3.2, 0.3, 0.2]
    doc["goal"]["attitude"] = [0.0, 0.0, float(np.pi / 2)]
    problem = PlanningProblem.from_scene(Scene.from_dict(doc, root / "data" / "scenes", "quarter_turn"))
    np.testing.assert_allclose(problem.goal, np.r_[3.2, 0.3, 0.2, 0.0, 0.0, np.pi / 2, np.zeros(6)])
    r = problem.solve("lqr_rrtstar", time=5.0, seed=0, stop_on_first=True)
    assert r.exact, r.status
    assert abs(r.states[-1][5] - np.pi / 2) <= problem.goal_region.getThreshold()
    flown = r.progress["nonlinear_check"]
    assert flown["collision_free"] and not flown["diverged"]
    assert problem.checker.trajectories_free(r.states[None])[0]


def test_turn_sampling_follows_the_interpolated_attitude(astrobee):
    """With a turn larger than the band, ``interpolated_attitude`` of the samples lie within the band
    of the start->goal attitude interpolated at their position's progress (checked in a plain loop)."""
    import yaml
    from pathlib import Path
    from ompl_lqr.scene import Scene

    root = Path(__file__).resolve().parents[1]
    doc = yaml.safe_load(open(root / "data" / "scenes" / "printer_to_site.yaml"))
    doc["goal"]["attitude"] = [0.0, 0.0, 1.5]
    problem = PlanningProblem.from_scene(Scene.from_dict(doc, root / "data" / "scenes", "turn"), astrobee)
    p = problem.make_planner("lqr_rrtstar", seed=3, goal_bias=0.0, interpolated_attitude=1.0)
    problem.ss.setPlanner(p)
    problem.ss.solve(0.05)
    p0, p1 = problem.start[:3], problem.goal[:3]
    for _ in range(200):
        x = p.sample()
        lam = min(1.0, max(0.0, float((x[:3] - p0) @ (p1 - p0) / ((p1 - p0) @ (p1 - p0)))))
        expected = problem.start[3:6] + lam * (problem.goal[3:6] - problem.start[3:6])
        assert np.all(np.abs(x[3:6] - expected) <= p.attitude_band + 1e-12)


def test_planning_all_16_states_solves_printer_to_site(astrobee):
    """planned="all": the arm joints and rates are planned too (16 states, 8 inputs)."""
    from ompl_lqr.scene import Scene

    problem = PlanningProblem.from_scene(Scene.load("printer_to_site"), astrobee, planned="all")
    assert problem.space.nx == 16
    r = problem.solve("lqr_rrtstar", iterations=3000, time=120.0, seed=0, stop_on_first=True)   # not load-dependent
    assert r.exact, r.status
    assert r.states.shape[1] == 16
    assert np.linalg.norm(r.states[-1][:3] - problem.goal[:3]) <= problem.goal_region.getThreshold()
    assert problem.checker.trajectories_free(r.states[None])[0]


def test_from_scene_takes_a_moving_start_at_a_start_time(astrobee):
    """A start in flight, given as a base state, a full robot state or a Pose, at a start time; bad
    starts are typed errors naming the field."""
    from ompl_lqr.scene import Scene
    from ompl_lqr.scene.scene import Pose

    scene = Scene.load("printer_to_site")
    lay = astrobee.layout
    base = scene.start.base_state()
    base[6:9] = [0.12, 0.0, 0.05]                       # heading for the pyramid
    base[11] = 0.05                                     # turning
    pr = PlanningProblem.from_scene(scene, astrobee, start=base, start_time=4.0)
    np.testing.assert_array_equal(pr.start, base)
    assert pr.start_time == 4.0 and pr.checker.start_time == 4.0
    full = pr.full_start
    np.testing.assert_array_equal(full[lay.base_states], base)
    np.testing.assert_array_equal(full[lay.joints], scene.start.state(lay)[lay.joints])
    full[lay.joint_rates] = 0.02                        # the arm moving: kept as the start, held in the plan
    pr_full = PlanningProblem.from_scene(scene, astrobee, start=full)
    np.testing.assert_array_equal(pr_full.full_start, full)
    assert np.all(pr_full.space.x_fixed[lay.joint_rates] == 0.0)
    pose = Pose(position=(0.75, 0.0, 0.0), velocity=(0.1, 0.0, 0.0))
    np.testing.assert_array_equal(PlanningProblem.from_scene(scene, astrobee, start=pose).start[6:9], [0.1, 0, 0])
    for bad, field in ((np.zeros(5), "start"), (np.r_[0.4, 0, 0, base[3:]], "start")):   # wrong size, at the printer
        with pytest.raises(InputError) as err:
            PlanningProblem.from_scene(scene, astrobee, start=bad)
        assert err.value.field == field


def test_a_start_faster_than_the_bounds_is_planned_from(astrobee):
    """A robot in flight may be faster than the nominal limits (0.2 m/s, 10 deg/s): the planning box
    is raised to cover it (5 % slack), only on those axes, and the plan starts at that state."""
    from ompl_lqr.scene import Scene

    scene = Scene.load("printer_to_site")
    base = scene.start.base_state()
    base[6], base[11] = 0.3, -0.4                        # 0.3 m/s, 0.4 rad/s (about 23 deg/s)
    pr = PlanningProblem.from_scene(scene, astrobee, start=base)
    low, high = pr.space.low, pr.space.high
    np.testing.assert_allclose(high[6:12], [0.315, 0.2, 0.2, 0.1745, 0.1745, 0.42])
    np.testing.assert_allclose(low[6:12], -high[6:12])
    np.testing.assert_array_equal(low[:6], scene.bounds.base_box()[0][:6])
    r = pr.solve("lqr_rrtstar", iterations=3000, time=120.0, seed=0, stop_on_first=True)
    assert r.exact, r.status
    np.testing.assert_array_equal(r.states[0], base)


def test_planning_from_a_moving_start_toward_a_keep_out(astrobee):
    """Heading for the pyramid at 0.12 m/s from t0 = 2 s: an exact solution whose first edge leaves
    the moving state (and keeps moving along it), free under a dense (5 mm) check, whose nonlinear
    flight was verified; the re-timed flight starts at that state and at t0 and stays clear."""
    from ompl_lqr.planning.postprocess import postprocess
    from ompl_lqr.scene import Scene
    from ompl_lqr.scene.clearance import polyline_clearance

    scene = Scene.load("printer_to_site")
    base = scene.start.base_state()
    base[6] = 0.12
    pr = PlanningProblem.from_scene(scene, astrobee, start=base, start_time=2.0)
    r = pr.solve("lqr_rrtstar", time=20.0, seed=0, stop_on_first=True)
    assert r.exact and r.progress["nonlinear_check"]["collision_free"]
    traj = r.trajectory
    np.testing.assert_array_equal(r.states[0], base)
    np.testing.assert_array_equal(pr.space.project(traj.x[0]), base)
    assert traj.t[0] == 2.0
    dt = traj.meta["dt"]
    assert traj.x[1, 0] - traj.x[0, 0] == pytest.approx(0.12 * dt, abs=0.01 * dt)   # still moving at first
    assert polyline_clearance(traj.x[:, :3], scene.keepouts, resolution=0.005).minimum > 0
    out = postprocess(pr, r.states, rng=np.random.default_rng(0), trajectory=traj)
    flown = out.retiming.trajectory
    np.testing.assert_array_equal(flown.x[0], pr.full_start)
    assert flown.t[0] == 2.0 and out.summary()["flown_status"] == "reached"
    assert polyline_clearance(flown.x[:, :3], scene.keepouts, resolution=0.005).minimum > 0


def test_iteration_budget_counts_planner_iterations_and_repeats_exactly():
    """A counting termination condition is an iteration budget: LQR-RRT* evaluates it once per
    iteration, so 150 iterations are 150 iterations (whatever the clock says, here a 60 s cap), and
    the same seed gives the same tree and path twice; og.RRTstar evaluates it once per iteration too."""
    runs = []
    for _ in range(2):
        pr = problem()
        res = pr.solve("lqr_rrtstar", time=60.0, iterations=150, seed=4)
        assert res.iterations == 150 and res.progress["iterations"] == 150
        assert res.stopped_by == "iterations" and res.reproducible and res.planning_time < 60.0
        runs.append(res)
    np.testing.assert_array_equal(runs[0].states, runs[1].states)
    assert runs[0].tree_size == runs[1].tree_size and runs[0].cost == runs[1].cost
    stock = problem().solve("rrtstar", time=60.0, iterations=200)
    assert stock.iterations == 200 and stock.stopped_by == "iterations"
    # RRTConnect stops at its first solution by itself: deterministic too, not the clock
    connect = problem().solve("rrtconnect", time=60.0, iterations=10_000)
    assert connect.exact and connect.stopped_by == "planner" and connect.iterations < 10_000


def test_time_budget_alone_is_reported_as_not_reproducible():
    res = problem().solve("lqr_rrtstar", time=0.05)
    assert res.stopped_by == "time" and not res.reproducible and res.iterations >= 1


@pytest.mark.parametrize("bad", [0, -3, 2.5, True, "many"])
def test_bad_iteration_budget_is_a_typed_error(bad):
    with pytest.raises(InputError, match="iterations"):
        problem().solve("lqr_rrtstar", iterations=bad)


@pytest.mark.parametrize("bad", [0.0, -1.0, float("nan"), float("inf"), "soon"])
def test_bad_time_budget_is_a_typed_error(bad):
    with pytest.raises(InputError, match="time"):
        problem().solve("lqr_rrtstar", time=bad)


# the shipped pitch_flip scene without its attitude_form (an Euler scene that a so3 robot may plan)
FLIP_SCENE = {"name": "flip", "bounds": {"position": {"low": [-1, -1, -1], "high": [2, 1, 1]}},
              "start": {"position": [0, 0, 0]},
              "goal": {"position": [1.0, 0, 0], "tolerance": 0.05,
                       "attitude": {"rotation_vector": [0, math.pi, 0]}},
              "obstacles": {"ellipsoids": [{"name": "rock", "center": [0.5, 0.6, 0.0], "semi_axes": [0.1] * 3}]}}


def test_so3_problem_centres_the_chart_half_way_and_converts_the_scene():
    from ompl_lqr.model import RobotModel
    from ompl_lqr.scene import Scene

    robot = RobotModel.load("astrobee_arm", attitude="so3")
    problem = PlanningProblem.from_scene(Scene.from_dict(FLIP_SCENE), robot)
    start, goal = problem.space.embed(problem.start), problem.space.embed(problem.goal)
    assert np.allclose(robot.rotation(start), np.eye(3), atol=1e-12)
    assert np.allclose(robot.rotation(goal), np.diag([-1.0, 1.0, -1.0]), atol=1e-12)
    assert np.isclose(np.linalg.norm(problem.start[3:6]), math.pi / 2)          # half a flip each side
    assert np.allclose(problem.space.low[3:6], -math.pi) and problem.space.attitude_form == "so3"
    with pytest.raises(InputError, match="so3"):
        PlanningProblem.from_scene(Scene.from_dict({**FLIP_SCENE, "attitude_form": "so3"}),
                                   RobotModel.load("astrobee_arm"))
    assert PlanningProblem.from_scene(Scene.from_dict({**FLIP_SCENE, "attitude_form": "so3"})).space.attitude_form == "so3"


def test_a_planned_180_degree_flip_is_flown():
    """LQR-RRT* (guided) plans the flip while moving 1 m past a rock (the shipped pitch_flip scene's
    problem), the post-processing re-times it on the so3 robot, and the LTV-MPC flies it."""
    from ompl_lqr.control import make_controller
    from ompl_lqr.control.simulator import simulate
    from ompl_lqr.model import RobotModel
    from ompl_lqr.planning.postprocess import postprocess
    from ompl_lqr.scene import Scene

    problem = PlanningProblem.from_scene(Scene.load("pitch_flip"))
    robot = problem.space.system
    result = problem.solve("lqr_rrtstar_guided", time=120.0, iterations=300, seed=0, stop_on_first=True)
    assert result.exact
    out = postprocess(problem, result.states, rng=np.random.default_rng(0))
    assert out.costs["flown_status"] == "reached"
    ref = out.retiming.trajectory
    log = simulate(robot, make_controller("ltv-mpc", robot, dt=0.1, keepouts=problem.checker.keepouts.ellipsoids),
                   ref, duration=ref.duration + 5.0, keepouts=problem.checker.keepouts.ellipsoids)
    R = robot.rotation(log.x[-1])
    assert np.allclose(R, np.diag([-1.0, 1.0, -1.0]), atol=0.01)
    assert np.linalg.norm(log.x[-1][:3] - [1.0, 0.0, 0.0]) < 0.06
    assert log.summary()["keepout_violated_steps"] == 0


def test_a_planned_leg_puts_the_arm_straight_up():
    """The shipped reach_up scene (attitude_form so3): the part above needs the base at pitch = pi/2
    exactly; planned, re-timed and flown, the end-effector ends on the part."""
    from ompl_lqr.control import make_controller
    from ompl_lqr.control.simulator import simulate
    from ompl_lqr.planning.postprocess import postprocess
    from ompl_lqr.scene import Scene

    problem = PlanningProblem.from_scene(Scene.load("reach_up"))
    robot = problem.space.system
    result = problem.solve("lqr_rrtstar_guided", time=120.0, iterations=300, seed=0, stop_on_first=True)
    assert result.exact
    out = postprocess(problem, result.states, rng=np.random.default_rng(0))
    ref = out.retiming.trajectory
    assert ref.meta["attitude_form"] == "so3" and np.allclose(ref.meta["chart_centre"], robot.chart_centre)
    log = simulate(robot, make_controller("ltv-mpc", robot, dt=0.1), ref, duration=ref.duration + 5.0)
    assert np.allclose(robot.rotation(log.x[-1]) @ [-1.0, 0.0, 0.0], [0.0, 0.0, 1.0], atol=5e-3)
    assert np.linalg.norm(robot.end_effector_position(log.x[-1]) - [0.3, 0.0, 0.8]) < 0.01
