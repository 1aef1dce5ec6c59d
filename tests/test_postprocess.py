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
from ompl_lqr.scene import EllipsoidSet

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
