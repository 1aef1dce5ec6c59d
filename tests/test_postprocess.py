"""postprocess(): smoothing, LQR re-timing and the reported costs and clearances of one planned path,
each checked against a computation of its own on a 3-D double integrator beside one ball (written-out
dynamics, scipy's Riccati solution, a 1 mm polyline distance test against the sphere)."""
import math

import numpy as np
import pytest

from _lqr_reference import dare, double_integrator_step, lqr_path_cost, polyline_points
from ompl_lqr.errors import InputError
from ompl_lqr.model.examples import double_integrator
from ompl_lqr.planning.postprocess import PostprocessOptions, postprocess
from ompl_lqr.planning.problem import PlanningProblem
from ompl_lqr.planning.space import LQRSpace
from ompl_lqr.planning.validity import PositionChecker
from ompl_lqr.scene import EllipsoidSet, Motion
from ompl_lqr.trajectory import Trajectory

Q, R = np.diag([1.0, 2.0, 3.0, 0.5, 0.5, 0.5]), np.diag([0.5, 1.0, 2.0])
START, GOAL = np.zeros(6), np.array([1.0, 0.0, 0.0, 0.0, 0.0, 0.0])
RADIUS = 0.2
# a detour away from a ball beside the straight line; every state at rest
DETOUR = np.array([START, [0.25, -0.2, 0, 0, 0, 0], [0.5, -0.3, 0, 0, 0, 0], [0.75, -0.2, 0.1, 0, 0, 0], GOAL])


def world(center) -> PlanningProblem:
    space = LQRSpace(double_integrator(3), planned="all", bounds=([-1] * 6, [2, 2, 2, 1, 1, 1]), Q=Q, R=R, dt=0.1)
    checker = PositionChecker(EllipsoidSet.from_semi_axes([center], [RADIUS] * 3), workspace=([-1] * 3, [2] * 3))
    return PlanningProblem(space, checker, START, GOAL)


def clearance(points, center) -> float:
    """Least distance from the polyline of positions (n, 3) to the sphere, sampled every 1 mm."""
    return float(np.min(np.linalg.norm(polyline_points(points, 1e-3) - center, axis=1)) - RADIUS)


def length(path) -> float:
    return sum(math.dist(a[:3], b[:3]) for a, b in zip(path[:-1], path[1:]))


@pytest.mark.parametrize("smoother", ["shortcut", "ompl", "lqr", "none"])
def test_smoothing_keeps_the_ends_never_lengthens_and_stays_clear(smoother):
    center = np.array([0.5, 0.35, 0.0])
    opts = PostprocessOptions(smoother=smoother)
    out = postprocess(world(center), DETOUR, rng=np.random.default_rng(0), options=opts)
    sm = out.smoothing
    np.testing.assert_allclose(sm.path[0], START, atol=1e-12)
    np.testing.assert_allclose(sm.path[-1], GOAL, atol=1e-12)
    assert sm.length_before == pytest.approx(length(DETOUR), rel=1e-12)
    assert sm.length_after == pytest.approx(length(sm.path), rel=1e-12)
    assert length(sm.path) <= length(DETOUR) + 1e-12
    assert sm.valid and clearance(sm.path[:, :3], center) >= 0.0
    if smoother in ("shortcut", "ompl"):      # the straight line is free: both find it
        assert length(sm.path) == pytest.approx(1.0, abs=1e-9)
    # the smoothing gain in LQR path cost: both paths resampled every 5 cm, one S (linear model)
    S, _ = dare(*double_integrator_step(3, 0.1), Q, R)
    assert sm.cost_before == pytest.approx(lqr_path_cost(polyline_points(DETOUR, 0.05), lambda b: S), rel=1e-9)
    assert sm.cost_after == pytest.approx(lqr_path_cost(polyline_points(sm.path, 0.05), lambda b: S), rel=1e-9)


@pytest.mark.parametrize("smoother", ["shortcut", "none"])
def test_retimed_trajectory_reaches_the_goal_and_reports_its_own_cost_and_clearances(smoother):
    """One corner 0.1 m above a ball: the shortcut smoother takes the straight line (0.4 m clear),
    without smoothing the tracker cuts the corner (the flight is clearer than the path). Each
    reported clearance is that of its own path: planned, smoothed, flown."""
    center = np.array([0.5, -0.6, 0.0])
    corner = np.array([START, [0.5, -0.3, 0, 0, 0, 0], GOAL])
    opts = PostprocessOptions(smoother=smoother)
    out = postprocess(world(center), corner, rng=np.random.default_rng(0), options=opts)
    s, tr = out.summary(), out.retiming.trajectory
    h = opts.tracker_h
    # reaches the goal, and is the double integrator's closed loop (its inputs replayed by hand)
    assert s["retimed_reached"] and s["retiming_status"] == "reached"
    assert np.max(np.abs(tr.x[-1] - GOAL)) <= opts.retiming.final_tol
    np.testing.assert_allclose(np.diff(tr.t), h, rtol=1e-12)
    A, B = double_integrator_step(3, h)
    x = tr.x[0].copy()
    for k in range(len(tr) - 1):
        x = A @ x + B @ tr.u[k]
        np.testing.assert_allclose(x, tr.x[k + 1], atol=1e-9)
    # the costs: sum_k h (1/2 e'Qe + 1/2 u'Ru) about the goal and sum_k h |u|^2, in a loop
    e = tr.x - GOAL
    lqr = sum(h * (0.5 * e[k] @ Q @ e[k] + 0.5 * tr.u[k] @ R @ tr.u[k]) for k in range(len(tr) - 1))
    effort = sum(h * tr.u[k] @ tr.u[k] for k in range(len(tr) - 1))
    assert s["lqr_cost"] == pytest.approx(lqr, rel=1e-9)
    assert s["control_effort"] == pytest.approx(effort, rel=1e-9)
    # settled: every position within its 2 % band (1 cm floor) from the settling time on, not before
    band = np.maximum(0.02 * np.abs(GOAL[:3] - START[:3]), 0.01)
    inside = np.all(np.abs(tr.x[:, :3] - GOAL[:3]) <= band, axis=1)
    after = tr.t >= s["settling_time"]
    assert 0 < s["settling_time"] < tr.duration and inside[after].all() and not inside[np.flatnonzero(after)[0] - 1]
    # clearances against the sphere at 1 mm: the corner path, the smoothed path, the flight
    planned, smoothed, flown = (clearance(P[:, :3], center) for P in (corner, out.smoothing.path, tr.x))
    assert s["planned_min_clearance"] == pytest.approx(planned, abs=2e-3)
    assert s["smoothed_min_clearance"] == pytest.approx(smoothed, abs=2e-3)
    assert s["min_clearance"] == s["retimed_min_clearance"] == pytest.approx(flown, abs=2e-3)
    if smoother == "shortcut":
        assert smoothed > planned + 0.2      # the straight line, not the corner
    else:
        assert flown > smoothed + 0.02       # the flight, not the path it tracks


def test_a_path_through_a_keepout_is_flagged():
    """The straight line through the ball's centre: the smoother cannot repair it (no free shortcut
    exists between its ends) and says so, every clearance is negative (-0.2 m at the centre)."""
    center = np.array([0.5, 0.0, 0.0])
    out = postprocess(world(center), np.array([START, GOAL]), rng=np.random.default_rng(0))
    s = out.summary()
    assert s["smoothing"]["valid"] is False
    assert s["planned_min_clearance"] == pytest.approx(-RADIUS, abs=1e-9)
    assert s["smoothed_min_clearance"] == pytest.approx(-RADIUS, abs=1e-9)
    flown = clearance(out.retiming.trajectory.x[:, :3], center)
    assert flown < 0 and s["min_clearance"] == pytest.approx(flown, abs=2e-3)
    assert s["retiming_attempts"] == PostprocessOptions().retiming.retries + 1   # it retried, then gave up
    # a flight through a keep-out is a failure, not a number: status, no cost, fallbacks tried
    assert s["flown_status"] == "collision" and s["lqr_cost"] == math.inf and s["control_effort"] == math.inf
    assert s["routes_tried"] == ["shortcut", "path"] and s["route"] == "shortcut" and not out.collision_free


# ---------------------------------------------------------------------------- moving keep-outs
def moving_world(*balls) -> PlanningProblem:
    """The 3-D double integrator among moving balls (radius RADIUS; (center, motion) each)."""
    keep = EllipsoidSet.from_semi_axes([c for c, _ in balls], [RADIUS] * 3, names=[f"ball_{i}" for i in range(len(balls))],
                                       motions=[m for _, m in balls])
    space = LQRSpace(double_integrator(3), planned="all", bounds=([-1] * 6, [2, 2, 2, 1, 1, 1]), Q=Q, R=R, dt=0.1)
    return PlanningProblem(space, PositionChecker(keep, workspace=([-1] * 3, [2] * 3)), START, GOAL)


# a ball crossing x = 0.5 along +y at 0.1 m/s: on the line y = 0 for t in [0.2, 4.2] s (the straight
# re-timed flight is there at t ~ 1.2 s), 2 cm off it at t = 0 where a time-free planner sees it
CROSSING = (np.array([0.5, -0.22, 0.0]), Motion.constant_velocity([0.0, 0.1, 0.0]))


def ball_center(ball, t):
    """Plain reference for the test balls' schedules: a constant velocity (extrapolated) or one
    piecewise-linear leg that stands still outside its waypoints."""
    center, motion = ball
    if motion.extrapolate:
        v = (motion.offsets[1] - motion.offsets[0]) / (motion.times[1] - motion.times[0])
        return center + (t - motion.times[0]) * v
    return center + np.array([np.interp(t, motion.times, motion.offsets[:, i]) for i in range(3)])


def dense_flown_clearance(flown, ball, sub=20):
    """The flight's positions interpolated ``sub`` times per step, each against the ball at that instant."""
    worst = np.inf
    for k in range(len(flown) - 1):
        for s in np.linspace(0, 1, sub + 1):
            p = flown.x[k, :3] + s * (flown.x[k + 1, :3] - flown.x[k, :3])
            t = flown.t[k] + s * (flown.t[k + 1] - flown.t[k])
            worst = min(worst, float(np.linalg.norm(p - ball_center(ball, t))) - RADIUS)
    return worst


def test_a_time_free_path_flown_into_a_crossing_keep_out_is_a_collision():
    """The straight line is free where the ball is at t = 0; flown at its re-timed times it meets
    the ball. Re-timing does not retry (slowing down would dodge it by luck), the un-smoothed
    fallback meets it too: the flight is reported as a collision (at the times it is flown)."""
    pr = moving_world(CROSSING)
    out = postprocess(pr, np.array([START, GOAL]), rng=np.random.default_rng(0))
    s = out.summary()
    assert s["planned_min_clearance"] > 0                       # the keep-out where it starts
    assert s["flown_status"] == "collision" and s["lqr_cost"] == math.inf and s["retiming_attempts"] == 1
    assert s["routes_tried"] == ["shortcut", "path"]
    assert s["min_clearance"] == pytest.approx(dense_flown_clearance(out.retiming.trajectory, CROSSING), abs=5e-3)
    assert s["min_clearance"] < -0.05


def test_a_time_aware_plan_is_flown_at_its_times_and_faster_than_following_it():
    """A plan that waits at the start until the ball has passed, then creeps on: free at its times.
    The time-free shortcut + re-timing throws its timing away and collides; the rule then flies the
    plan's timed shortcut, which keeps clear at the flown times and costs less than following the
    plan itself."""
    pr = moving_world(CROSSING)
    h = 0.1
    wait = np.tile(START, (120, 1))                                   # 12 s at the start
    creep = np.zeros((101, 6))
    creep[:, 0], creep[:-1, 3] = np.linspace(0.0, 1.0, 101), 0.1     # 0.1 m/s for 10 s
    X = np.vstack([wait, creep[1:]])
    plan = Trajectory(h * np.arange(len(X)), X, np.zeros((len(X), 3)), {"kind": "planned"})
    assert dense_flown_clearance(plan, CROSSING) > 0
    out = postprocess(pr, X, rng=np.random.default_rng(0), trajectory=plan)
    s = out.summary()
    assert s["routes_tried"][:2] == ["shortcut", "timed"] and s["route"] == "timed"
    assert s["flown_status"] == "reached" and out.collision_free and s["holds_at_goal"]
    assert dense_flown_clearance(out.retiming.trajectory, CROSSING) > 0
    followed = postprocess(pr, X, rng=np.random.default_rng(0), trajectory=plan,
                           options=PostprocessOptions(reference="trajectory")).summary()
    assert followed["flown_status"] == "reached" and s["lqr_cost"] < followed["lqr_cost"]
    assert out.retiming.trajectory.duration < followed["retimed_duration"]
    # a "plan" whose own timing meets the ball (the straight line, timed): no timed shortcut of it
    fast = Trajectory(h * np.arange(11), np.c_[np.linspace(START, GOAL, 11)[:, :3], np.zeros((11, 3))],
                      np.zeros((11, 3)), {"kind": "planned"})
    s = postprocess(pr, fast.x, rng=np.random.default_rng(0), trajectory=fast).summary()
    assert "timed" not in s["routes_tried"] and s["flown_status"] == "collision"


def test_a_flight_that_cannot_hold_at_the_goal_is_a_collision():
    """A ball that passes through the goal 17 s after the flight has arrived: the flight itself is
    clear, but the robot holding at the goal would be hit."""
    through_goal = (np.array([1.0, -1.5, 0.0]), Motion(np.array([0.0, 40.0]), np.array([[0, 0, 0], [0, 3.0, 0]])))
    pr = moving_world(through_goal)
    s = postprocess(pr, np.array([START, GOAL]), rng=np.random.default_rng(0)).summary()
    assert s["min_clearance"] > 0 and not s["holds_at_goal"]
    assert s["flown_status"] == "collision" and s["lqr_cost"] == math.inf


@pytest.mark.parametrize("states, options, field", [
    (np.zeros((3, 4)), PostprocessOptions(), "states"),                 # not the space's 6 states
    (np.zeros((1, 6)), PostprocessOptions(), "states"),                 # a single state is no path
    (np.zeros(6), PostprocessOptions(), "states"),
    (DETOUR, PostprocessOptions(reference="planned"), "reference"),
    (DETOUR, PostprocessOptions(smoother="spline"), "smoother"),
])
def test_bad_input_is_a_typed_error_naming_the_field(states, options, field):
    with pytest.raises(InputError) as err:
        postprocess(world([0.5, 0.35, 0.0]), states, rng=np.random.default_rng(0), options=options)
    assert err.value.field == field and str(err.value).startswith(field)


# ---------------------------------------------------------------------------- the shipped moving scenes
def test_time_free_plans_collide_on_the_moving_scenes_and_time_aware_ones_do_not(astrobee):
    """crossing and drifting_part: a plan that is free where the keep-outs are at t = 0 (the straight
    route; a detour beside the pyramid) collides when flown at its re-timed times (on the way, or
    while holding at the goal). LQR-RRT* plans at the times the robot is there: its solution is free
    at its times (dense check) and post-processing finds a flight that is free at its own."""
    from ompl_lqr.scene import Scene
    from ompl_lqr.scene.clearance import polyline_clearance

    for name, via in (("crossing", []), ("drifting_part", [[1.2, -0.75, 0.1], [2.8, -0.75, 0.1]])):
        scene = Scene.load(name)
        pr = PlanningProblem.from_scene(scene, astrobee)
        path = np.array([pr.start] + [np.r_[p, np.zeros(9)] for p in via] + [pr.goal])
        assert pr.checker.trajectories_free(path[None])[0]            # free at t = 0
        s = postprocess(pr, path, rng=np.random.default_rng(0)).summary()
        assert s["flown_status"] == "collision" and s["lqr_cost"] == math.inf, name
    r = pr.solve("lqr_rrtstar", time=30.0, seed=0, stop_on_first=True)            # drifting_part
    assert r.exact
    traj = r.trajectory
    assert polyline_clearance(traj.x[:, :3], pr.checker.keepouts, traj.t, resolution=0.01).minimum > 0
    out = postprocess(pr, r.states, rng=np.random.default_rng(0), trajectory=traj)
    flown = out.retiming.trajectory
    assert out.summary()["flown_status"] == "reached" and out.summary()["holds_at_goal"]
    assert polyline_clearance(flown.x[:, :3], pr.checker.keepouts, flown.t, resolution=0.01).minimum > 0


def test_a_planners_followed_trajectory_competes_with_the_retimed_path_on_a_static_scene():
    """The rule is the same for every planner: the shortcut + re-timed flight is flown and, for a
    planner that gave its timed trajectory, that trajectory followed is flown too, even when the
    first is free; the cheaper free flight is kept (its cost = the min of the two flown alone)."""
    pr = world([0.5, 0.6, 0.0])                                      # the ball well off the line
    h = 0.1
    for speed in (0.05, 0.25):                                       # a slow and a brisk plan
        n = int(round(1.0 / (speed * h)))
        X = np.zeros((n + 1, 6))
        X[:, 0], X[:-1, 3] = np.linspace(0.0, 1.0, n + 1), speed
        plan = Trajectory(h * np.arange(n + 1), X, np.zeros((n + 1, 3)), {"kind": "planned"})
        out = postprocess(pr, X, rng=np.random.default_rng(0), trajectory=plan).summary()
        alone = postprocess(pr, X, rng=np.random.default_rng(0)).summary()
        followed = postprocess(pr, X, rng=np.random.default_rng(0), trajectory=plan,
                               options=PostprocessOptions(reference="trajectory")).summary()
        assert alone["route"] == "shortcut" and alone["flown_status"] == "reached"
        assert "trajectory" not in alone["routes_tried"]                  # a path-only planner: step 1
        assert out["routes_tried"] == ["shortcut", "trajectory"] and out["flown_status"] == "reached"
        assert out["lqr_cost"] == pytest.approx(min(alone["lqr_cost"], followed["lqr_cost"]), rel=1e-12)
        assert out["route"] == ("shortcut" if alone["lqr_cost"] <= followed["lqr_cost"] else "trajectory")
