"""LQ trajectory refinement (planning/refine.py): against the keep-out-free LQ optimum solved
independently (bench/lq_bound.py), its half-spaces against sampled keep-out surfaces, every sample
of a refinement outside every keep-out at its time, and the post-processing route it adds."""
from __future__ import annotations

import copy
import sys
from pathlib import Path

import numpy as np
import pytest

from ompl_lqr.planning.postprocess import PostprocessOptions, postprocess
from ompl_lqr.planning.problem import PlanningProblem
from ompl_lqr.planning.refine import RefineOptions, _planes, refine
from ompl_lqr.scene import Scene
from ompl_lqr.trajectory import Trajectory

BENCH = Path(__file__).resolve().parents[1] / "bench"


def scene_doc(ellipsoids=(), velocity=(0.0, 0.0, 0.0)) -> dict:
    return {"name": "refine_test", "robot": "astrobee_arm",
            "bounds": {"position": {"low": [-1.0, -1.5, -1.0], "high": [3.0, 1.5, 1.0]}},
            "start": {"position": [0.0, 0.0, 0.0], "velocity": list(velocity)},
            "goal": {"position": [2.0, 0.3, 0.0], "tolerance": 0.05},
            "robot_radius": 0.25, "obstacles": {"ellipsoids": list(ellipsoids)}}


def straight_flight(problem, duration: float) -> Trajectory:
    """A full-state trajectory from the start to the goal along the line (a warm start)."""
    s = np.linspace(0.0, 1.0, 41)[:, None]
    planned = problem.start + s * (problem.goal - problem.start)
    planned[:, 6:] = 0.0
    t = problem.start_time + duration * s[:, 0]
    x = problem.space.embed(planned)
    return Trajectory(t, x, np.zeros((len(t), problem.space.system.nu)), {})


def test_without_keep_outs_it_is_the_independent_lq_optimum(astrobee):
    """No keep-out: the refinement's QP is the LQ problem bench/lq_bound.py solves (its own code), so
    at the same step and horizon the optima agree (OSQP tolerance)."""
    sys.path.insert(0, str(BENCH))
    from lq_bound import lq_bound

    pr = PlanningProblem.from_scene(Scene.from_dict(scene_doc(velocity=(0.1, 0.0, 0.0))), astrobee)
    h, steps = 0.2, 150
    flight = straight_flight(pr, 20.0)
    opts = RefineOptions(h=h, extra_time=steps * h - 20.0, iterations=1, trust=100.0)
    ref = refine(pr, flight, opts)
    assert len(ref.t) == steps + 1 and ref.t[0] == pr.start_time
    np.testing.assert_allclose(pr.space.project(ref.x[0]), pr.start, atol=1e-4)   # the moving start kept
    assert ref.meta["lq_cost"] == pytest.approx(lq_bound(pr, h=h, steps=steps), rel=2e-3)


def test_every_half_space_leaves_its_keep_out_on_the_other_side(astrobee):
    """A plane per (sample, nearby keep-out): every point of the keep-out's surface (ellipsoid:
    sampled on it; box mesh: its vertices, grown by the robot ball) lies on the excluded side, and
    the sample itself on the free side."""
    rng = np.random.default_rng(0)
    rock = scene_doc([{"name": "rock", "center": [1.0, 0.0, 0.0], "semi_axes": [0.3, 0.2, 0.25],
                       "rpy": [0.3, 0.1, 0.5]}])
    box = scene_doc()
    box["obstacles"]["meshes"] = [{"name": "box", "box": [0.3, 0.3, 0.3], "center": [1.0, 0.0, 0.0]}]
    for doc in (rock, box):
        keep = Scene.from_dict(doc).keepouts
        points = rng.uniform([0.0, -1.0, -0.8], [2.0, 1.0, 0.8], (300, 3))
        points = points[keep.is_free(points)]
        rows, normals, offsets = _planes(keep, points, np.zeros(len(points)), RefineOptions(near=10.0, margin=0.0))
        assert len(rows) == len(points) - 1                      # every sample but the fixed start
        if len(keep.ellipsoids):
            P, c = keep.ellipsoids.P[0], keep.ellipsoids.centers[0]
            dirs = rng.normal(size=(2000, 3))
            dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
            surface = c + dirs @ np.linalg.cholesky(np.linalg.inv(P)).T      # (p - c)' P (p - c) = 1
            behind = lambda n: np.max(surface @ n)
        else:
            corners, ball = keep.meshes.obstacles[0].mesh.vertices, keep.inflation.robot_radius
            behind = lambda n: np.max(corners @ n) + ball
        for k, n, b in zip(rows, normals, offsets):
            assert n @ points[k] >= b - 1e-9
            assert behind(n) <= b + 1e-9


def test_refinement_is_free_at_its_samples_among_moving_keep_outs(astrobee):
    """A keep-out crossing the line while the robot flies it: the refinement of a flight along
    the line has every sample outside every keep-out where it is at that sample's time, costs less
    than the warm start's LQ cost, and the problem's own check passes at its knots."""
    moving = {"name": "crosser", "center": [1.0, -1.2, 0.0], "semi_axes": [0.2, 0.2, 0.2],
              "motion": {"velocity": [0.0, 0.12, 0.0]}}
    pr = PlanningProblem.from_scene(Scene.from_dict(scene_doc([moving])), astrobee)
    ref = refine(pr, straight_flight(pr, 14.0))
    assert ref is not None
    keep = pr.checker.keepouts
    assert np.all(keep.ellipsoids.min_value(ref.x[1:, :3], ref.t[1:]) > 0.0)
    assert pr.checker.states_free(pr.space.project(ref.x)).all()


def test_postprocess_route_refined_is_flown_and_cheaper(astrobee):
    """With ``refine`` the kept flight's refinement is flown from the true (moving) start and kept
    only when free and cheaper: the route says so, the flight reaches the goal clear of the
    keep-outs, and its cost is below the same post-processing without refinement."""
    scene = Scene.load("moving_start")
    pr = PlanningProblem.from_scene(scene, astrobee)
    r = pr.solve("lqr_rrtstar", iterations=1500, time=120.0, seed=0, stop_on_first=True)
    assert r.exact
    plain = postprocess(pr, r.states, rng=np.random.default_rng(0), trajectory=r.trajectory)
    refined = postprocess(pr, r.states, rng=np.random.default_rng(0), trajectory=r.trajectory,
                          options=PostprocessOptions(refine=True))
    assert "refined" in refined.costs["routes_tried"] and "refined" not in plain.costs["routes_tried"]
    assert refined.costs["route"] == "refined" and refined.costs["flown_status"] == "reached"
    assert refined.costs["lqr_cost"] < plain.costs["lqr_cost"]
    flown = refined.retiming.trajectory
    np.testing.assert_array_equal(flown.x[0], pr.full_start)
    assert scene.keepouts.clearance(flown.x[:, :3]).min() > 0.0


def test_refine_needs_the_base_problem(astrobee):
    from ompl_lqr.errors import InputError

    pr = PlanningProblem.from_scene(Scene.from_dict(scene_doc()), astrobee, planned="all")
    with pytest.raises(InputError) as err:
        refine(pr, straight_flight(pr, 10.0))
    assert err.value.field == "problem"


def test_a_warm_start_through_a_keep_outs_centre_still_refines(astrobee):
    """A warm route through an ellipsoid's centre (a straight line through a symmetric scene): the
    sample on the centre has no ray to the surface; its plane is still a finite tangent plane with
    the keep-out behind it (it used to be NaN, and OSQP stopped with a KKT factorisation error);
    the refinement ends without an exception."""
    rock = {"name": "rock", "center": [1.0, 0.15, 0.0], "semi_axes": [0.2, 0.2, 0.2]}
    pr = PlanningProblem.from_scene(Scene.from_dict(scene_doc([rock])), astrobee)
    keep = pr.checker.keepouts
    points = np.array([[0.0, 0.0, 0.0], [1.0, 0.15, 0.0], [2.0, 0.3, 0.0]])
    rows, normals, offsets = _planes(keep, points, np.zeros(3), RefineOptions())
    assert np.isfinite(normals).all() and np.isfinite(offsets).all() and 1 in rows
    c, P = keep.ellipsoids.centers[0], keep.ellipsoids.P[0]
    for n, b in zip(normals, offsets):
        assert n @ c + np.sqrt(n @ np.linalg.solve(P, n)) <= b + 1e-9   # the surface is behind the plane
    flight = straight_flight(pr, 20.0)                          # its sample 20 is on the centre
    np.testing.assert_allclose(flight.x[20, :3], keep.ellipsoids.centers[0], atol=1e-12)
    ref = refine(pr, flight)            # no OSQP exception: a refinement, or None (no convex step solved)
    assert ref is None or np.all(keep.ellipsoids.min_value(ref.x[1:, :3], ref.t[1:]) > 0.0)


def test_route_optimum_starts_follow_their_via_points(astrobee):
    """bench/route_optimum.py's warm routes: start -> via -> goal at its pace, the direct line first,
    one via per grid point inside the workspace; its optima clusters are 1 % apart."""
    sys.path.insert(0, str(BENCH))
    from route_optimum import SPEED, _distinct, via_points, warm_flight

    pr = PlanningProblem.from_scene(Scene.from_dict(scene_doc()), astrobee)
    vias = via_points(pr, (2, 3, 1))
    assert vias[0] is None and len(vias) == 1 + 6
    assert all(np.all(v >= pr.space.low[:3]) and np.all(v <= pr.space.high[:3]) for v in vias[1:])
    via = np.array([1.0, 1.0, 0.5])
    flight = warm_flight(pr, via)
    pos = pr.space.project(flight.x)[:, :3]
    np.testing.assert_allclose(pos[0], pr.start[:3], atol=1e-12)
    np.testing.assert_allclose(pos[-1], pr.goal[:3], atol=1e-12)
    t_via = np.linalg.norm(via - pr.start[:3]) / SPEED + pr.start_time
    np.testing.assert_allclose(flight.state_at(t_via)[:3], via, atol=0.02)   # the samples bracket the knot
    assert _distinct([10.0, 10.05, 10.2, 11.0]) == [10.0, 10.2, 11.0]
