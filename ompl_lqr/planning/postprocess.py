"""Every planner's path through the same post-processing: shortcut smoothing, LQR re-timing on the
nonlinear model, a dense keep-out check and the LQR cost / control effort of the result.

    out = postprocess(problem, result.states, rng=np.random.default_rng(seed))
    out.smoothing.path, out.retiming.trajectory, out.summary()

The smoother and the planner share one validity check (:func:`problem_check`: the problem's own
PositionChecker on the states, plus the exact segment-vs-ellipsoid test). The re-timing tracks the
smoothed waypoints with the *full* system (the robot's 16 states: the arm is held by the same LQR at
the configuration the planner locked it in), so the re-timed trajectory is what the controllers get.

Every flight is checked against the keep-outs at the times it is flown (moving ones where their
schedules put them) from the problem's start state and start time. The post-processing rule
(:func:`postprocess`, the same for every planner): the shortcut + re-timed flight is flown; a planner
that gave its timed trajectory also has it followed (``track_reference``) and, among moving
keep-outs, shortcut in space and time (:mod:`.timed_path`); the cheapest collision-free of these is
kept. Only while none is free is the un-smoothed path re-timed. When none is free, the first flight
is reported with ``flown_status = "collision"`` and infinite costs (a failure, not a number).

Costs compare across planners: ``lqr_cost`` = sum_k h (1/2 e'Qe + 1/2 u'Ru) of the re-timed
trajectory about the goal (Q, R: the planner's LQR weights on the planned states / inputs),
``control_effort`` = sum_k h |u|^2 over the planned inputs; the smoothing gain is reported in
position arc length and in the LQR path cost of both paths resampled at ``cost_spacing`` (the LQR
metric is quadratic per edge, so it is only comparable between equally spaced paths).
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from ..control.setpoint import SetpointTracker
from ..errors import InputError
from ..scene.clearance import densify_polyline, is_moving, polyline_clearance
from ..scene.moving import hold_values, split_moving
from .objective import path_cost
from .refine import RefineOptions, refine
from .retiming import RetimingOptions, RetimingResult, retime_path, track_reference, trajectory_cost
from .smoothing import (PolylineCheck, SmoothingResult, lqr_shortcut, ompl_shortcut, path_length, random_shortcut,
                        segment_test, tracker_steer)
from .timed_path import TimedCheck, TimedOptions, TimedPath, timed_shortcut
from .timing import TimedChecker

SMOOTHERS = ("shortcut", "ompl", "lqr", "none")
REFERENCES = ("path", "trajectory")


def replace_options(options, **changes):
    from dataclasses import replace

    return replace(options, **changes)


@dataclass(frozen=True)
class PostprocessOptions:
    smoother: str = "shortcut"        # shortcut (seeded straight-line shortcuts: reproducible), ompl
    #                                   (PathSimplifier.simplifyMax), lqr (LQR-steer shortcuts), none
    shortcut_iterations: int = 300
    shortcut_margin: float = 0.05     # m: extra clearance of every new shortcut segment (smoother "shortcut")
    ompl_method: str = "max"
    lqr_iterations: int = 60
    lqr_seconds: float = 10.0
    tracker_h: float = 0.1
    q_config: float = 200.0           # tracking weights: configuration, rates, inputs (~0.15 m/s cruise)
    q_rate: float = 1.0
    r_input: float = 1.0
    retiming: RetimingOptions = field(default_factory=lambda: RetimingOptions(
        advance_tol=0.2, spacing=0.05, simplify_tol=0.01, max_time=120.0, max_steps=1500, retries=6,
        retry_factor=0.8))
    cost_spacing: float = 0.05
    gain_resolution: float = 0.02     # rad: the tracker's gain cache key (attitude + joints) resolution
    reference: str = "path"           # path: re-time the smoothed path's vertices; trajectory: follow the
    #                                   planner's own time-parameterised trajectory when one is given
    fallback: bool = True             # a flight that collides: fly the fallbacks (module doc) in turn
    timed: TimedOptions = field(default_factory=TimedOptions)   # the timed shortcut fallback
    refine: bool = False              # then LQ-refine the kept flight among the keep-outs (refine.py)
    refinement: RefineOptions = field(default_factory=RefineOptions)


@dataclass
class ProcessedPath:
    smoothing: SmoothingResult
    retiming: RetimingResult
    costs: dict
    planned_clearance: float
    smoothed_clearance: float

    @property
    def collision_free(self) -> bool:
        """The flown trajectory cleared every keep-out at its times."""
        return self.retiming.min_clearance >= 0.0

    def summary(self) -> dict:
        r = self.retiming
        return {"smoothing": self.smoothing.summary(),
                "settling_time": r.settling_time, "retimed_reached": r.reached,
                "retimed_duration": r.trajectory.duration, "retimed_min_clearance": r.min_clearance,
                "retiming_attempts": r.attempts, "min_clearance": r.min_clearance, "planned_min_clearance": self.planned_clearance,
                "smoothed_min_clearance": self.smoothed_clearance, **self.costs}


def problem_check(problem, margin: float = 0.0) -> PolylineCheck:
    """The planner's validity (PositionChecker: workspace box + keep-outs) at its motion resolution,
    plus the exact straight-segment test against the inflated ellipsoids (grown by a further
    ``margin`` [m]: new shortcut segments keep that much room for the tracker's corner cutting)."""
    checker = problem.checker
    pos = checker.position_indices
    return PolylineCheck(lambda X: checker.states_free(X), checker.resolution, channels=pos,
                         segments_free=segment_test(checker.keepouts, pos, margin))


def configuration_channels(system) -> tuple[int, ...]:
    """Indices of the configuration (not the rates): the robot's coordinates, else the first half."""
    layout = getattr(system, "layout", None)
    n = layout.n_coords if layout is not None else system.nx // 2
    return tuple(range(n))


def gain_channels(system) -> tuple[int, ...] | None:
    """The channels a robot's hover linearisation depends on (attitude, joints); None otherwise."""
    layout = getattr(system, "layout", None)
    if layout is None:
        return None
    idx = np.arange(layout.nx)
    return tuple(int(i) for i in np.concatenate([idx[layout.attitude], idx[layout.joints]]))


def make_tracker(space, options: PostprocessOptions) -> SetpointTracker:
    system = space.system
    conf = configuration_channels(system)
    q = np.full(system.nx, options.q_rate)
    q[list(conf)] = options.q_config
    return SetpointTracker(system, h=options.tracker_h, Q=np.diag(q), R=options.r_input * np.eye(system.nu),
                           limits=getattr(system, "limits", None), gain_channels=gain_channels(system),
                           gain_resolution=options.gain_resolution)


def resampled_cost(space, path: np.ndarray, spacing: float) -> float:
    pos = list(range(min(3, path.shape[1])))
    return path_cost(space, densify_polyline(path, spacing, channels=pos))


def smooth(problem, states: np.ndarray, options: PostprocessOptions, rng: np.random.Generator,
           tracker: SetpointTracker | None = None) -> SmoothingResult:
    space = problem.space
    check = problem_check(problem)
    conf = [i for i in range(6) if i < space.nx]          # position + attitude of the planned state
    if options.smoother == "shortcut":
        res = random_shortcut(states, problem_check(problem, options.shortcut_margin), rng=rng,
                              iterations=options.shortcut_iterations, channels=conf)
    elif options.smoother == "ompl":
        res = ompl_shortcut(problem.si, states, goal=problem.goal_region, method=options.ompl_method,
                            check=check, channels=conf)
    elif options.smoother == "lqr":
        tracker = tracker or make_tracker(space, options)
        full_conf = configuration_channels(space.system)
        steer = tracker_steer(tracker, tol=0.02, max_steps=int(60 / tracker.h), channels=full_conf,
                              embed=space.embed, project=space.project)
        res = lqr_shortcut(states, steer, check, rng=rng, iterations=options.lqr_iterations, channels=conf,
                           max_seconds=options.lqr_seconds)
    elif options.smoother == "none":
        res = SmoothingResult(states.copy(), "none", path_length(states, conf), path_length(states, conf),
                              0.0, 0.0, 0, 0, 0.0, bool(check(states)))
    else:
        raise InputError("smoother", options.smoother, f"must be one of {SMOOTHERS}")
    # the gain in LQR path cost, both paths resampled alike (module doc)
    res.cost_before = resampled_cost(space, states, options.cost_spacing)
    res.cost_after = resampled_cost(space, res.path, options.cost_spacing)
    res.length_before = path_length(states, [0, 1, 2])
    res.length_after = path_length(res.path, [0, 1, 2])
    return res


def postprocess(problem, states, *, rng: np.random.Generator,
                options: PostprocessOptions = PostprocessOptions(), trajectory=None) -> ProcessedPath:
    """Smooth, re-time and evaluate one planned path (module doc). ``trajectory``: the planner's
    time-parameterised solution (LQR-RRT*'s ``solution_trajectory()``, full robot state); with
    ``options.reference == "trajectory"`` it is followed instead of re-timing the smoothed path."""
    states = np.asarray(states, float)
    if states.ndim != 2 or states.shape[1] != problem.space.nx or len(states) < 2:
        raise InputError("states", states.shape, f"expected a path (n >= 2, {problem.space.nx})")
    if options.reference not in REFERENCES:
        raise InputError("reference", options.reference, f"must be one of {REFERENCES}")
    space = problem.space
    tracker = make_tracker(space, options)
    keepouts = problem.checker.keepouts
    ropts = options.retiming
    if ropts.channels is None:
        from dataclasses import replace

        ropts = replace(ropts, channels=configuration_channels(space.system))
    t0 = time.perf_counter()
    x0 = problem.full_start if np.allclose(states[0], problem.start) else None   # a moving start flown as it is
    if options.reference == "trajectory" and trajectory is not None:
        sm = smooth(problem, states, replace_options(options, smoother="none"), rng, tracker)
        rt = track_reference(tracker, trajectory, ropts, keepouts=keepouts, x0=x0)
        route, tried = "trajectory", ["trajectory"]
    else:
        sm = smooth(problem, states, options, rng, tracker)
        rt = retime_path(tracker, space.embed(sm.path), ropts, keepouts=keepouts, x0=x0,
                         start_time=problem.start_time)
        route, tried = "shortcut", ["shortcut"]
        if options.fallback:
            sm, rt, route = _apply_rule(problem, (route, sm, rt), tried,
                                        _fallbacks(problem, states, trajectory, tracker, ropts, options, rng, x0))
    unrefined = None
    if options.refine:
        unrefined = flown_score(problem, rt)
        rt, route = _refined(problem, rt, route, unrefined, tried, tracker, ropts, options.refinement, x0)
    seconds = time.perf_counter() - t0
    traj = rt.trajectory
    traj.meta.update({"planned_states": space.planned.tolist(), "smoother": sm.method})
    layout = getattr(space.system, "layout", None)
    if layout is not None:
        traj.meta.update(state_names=layout.state_names(), input_names=layout.input_names())
        if layout.attitude_form == "so3":     # what a later flight needs to read the states (track)
            traj.meta.update(attitude_form="so3", chart_centre=space.system.chart_centre.tolist())
    costs = flown_costs(space, rt)
    holds = holds_at_goal(rt.trajectory, keepouts)
    status = "collision" if rt.min_clearance < 0.0 or not holds else rt.status   # reached | step_budget | collision
    if status != "reached":   # a flight that collides or never arrives has no comparable cost (a failure)
        costs.update(lqr_cost=float("inf"), control_effort=float("inf"))
    costs.update(retiming_status=rt.status, flown_status=status, holds_at_goal=holds, route=route, routes_tried=tried,
                 unrefined_lqr_cost=unrefined,
                 retiming_steps=rt.steps, postprocess_seconds=seconds,
                 reference=options.reference if trajectory is not None else "path")
    return ProcessedPath(sm, rt, costs, _clearance(states, keepouts, problem, trajectory),
                         _clearance(sm.path, keepouts, problem, getattr(sm, "timed", None)))


def flown_costs(space, rt: RetimingResult) -> dict:
    """The re-timed trajectory's costs on the planned coordinates with the planner's weights, about
    its last set-point (:func:`~.retiming.trajectory_cost`)."""
    from ..trajectory import Trajectory

    traj = rt.trajectory
    planned_traj = Trajectory(traj.t, space.project(traj.x), traj.u[:, space.inputs])
    return trajectory_cost(planned_traj, space.project(rt.waypoints[-1]), space.Q, space.R)


def _apply_rule(problem, first, tried: list, fallbacks):
    """The post-processing rule (module doc): (smoothing, re-timing, route) of the kept flight. The
    first flight is flown; among moving keep-outs the planner's timed shortcut and on any scene its
    timed trajectory followed are flown as well, and the cheapest collision-free flight is kept;
    the un-smoothed path (tried before the followed trajectory) only while nothing is free. Nothing free: the first flight
    (reported as a collision)."""
    keepouts = problem.checker.keepouts
    best, best_cost = first, flown_score(problem, first[2])
    moving = keepouts is not None and is_moving(keepouts)
    for name, fly in fallbacks:
        compared = name == "trajectory" or (moving and name == "timed")
        if np.isfinite(best_cost) and not compared:
            continue
        sm, rt = fly()
        tried.append(name)
        cost = flown_score(problem, rt)
        if cost < best_cost:
            best, best_cost = (name, sm, rt), cost
    name, sm, rt = best
    return sm, rt, name


def _refined(problem, rt: RetimingResult, route: str, cost: float, tried: list, tracker, ropts,
             options: RefineOptions, x0):
    """The kept flight (of ``cost``: :func:`flown_score`), or its LQ refinement (:mod:`.refine`) flown the
    same way when the kept flight is free and the refinement free and cheaper (route ``refined``)."""
    if not np.isfinite(cost):
        return rt, route
    tried.append("refined")
    flown, refined_cost = fly_refined(problem, rt.trajectory, tracker, ropts, options, x0)
    return (flown, "refined") if refined_cost < cost else (rt, route)


def fly_refined(problem, flight, tracker, ropts, options: RefineOptions = RefineOptions(), x0=None):
    """(flight, :func:`flown_score`) of the LQ refinement near ``flight`` (any timed trajectory whose
    positions give the route) flown by ``tracker`` from ``x0`` and checked like every flight;
    (None, inf) when no convex step solves."""
    reference = refine(problem, flight, options)
    if reference is None:
        return None, float("inf")
    flown = track_reference(tracker, reference, ropts, keepouts=problem.checker.keepouts, x0=x0)
    return flown, flown_score(problem, flown)


def flown_score(problem, rt: RetimingResult) -> float:
    """A flight's LQR cost when it reaches the goal clear of the keep-outs and can hold there; inf
    otherwise (the rule's ranking)."""
    return flown_costs(problem.space, rt)["lqr_cost"] if _flown_ok(rt, problem.checker.keepouts) else float("inf")


def _flown_ok(rt: RetimingResult, keepouts) -> bool:
    return rt.reached and rt.min_clearance >= 0.0 and holds_at_goal(rt.trajectory, keepouts)


def holds_at_goal(flown, keepouts) -> bool:
    """The robot can hold where the flight ends, from its last time on, clear of every moving
    keep-out (their whole schedules; static ones are the flight's own check)."""
    if keepouts is None or not is_moving(keepouts):
        return True
    moving = split_moving(keepouts)[1]
    return bool(hold_values(moving, flown.x[-1:, :3], flown.t[-1])[0] >= 0.0)


def _clearance(states, keepouts, problem, timed) -> float:
    """A path's clearance at its times when it has them (the planner's own dense trajectory, a timed
    shortcut), else where the keep-outs are at the start time."""
    P = np.asarray(states, float)[:, :3]
    t = getattr(timed, "t", None)
    if t is None or len(t) != len(P):
        t = np.full(len(P), problem.start_time)
    return polyline_clearance(P, keepouts, t).minimum


def _fallbacks(problem, states, trajectory, tracker, ropts, options, rng, x0):
    """(name, fly() -> (SmoothingResult, RetimingResult)) in the order the rule tries them."""
    space, keepouts = problem.space, problem.checker.keepouts

    def timed():
        sm, ref = timed_smoothing(problem, trajectory, rng, options)
        return sm, track_reference(tracker, ref, ropts, keepouts=keepouts, x0=x0, feedforward=False)

    def unsmoothed():
        sm = smooth(problem, states, replace_options(options, smoother="none"), rng, tracker)
        return sm, retime_path(tracker, space.embed(states), ropts, keepouts=keepouts, x0=x0,
                               start_time=problem.start_time)

    def followed():
        sm = smooth(problem, states, replace_options(options, smoother="none"), rng, tracker)
        return sm, track_reference(tracker, trajectory, ropts, keepouts=keepouts, x0=x0)

    out = [("timed", timed)] if trajectory is not None and timed_plan_free(problem, trajectory) else []
    out.append(("path", unsmoothed))
    if trajectory is not None:
        out.append(("trajectory", followed))
    return out


def timed_plan_free(problem, trajectory) -> bool:
    """The timed shortcut starts from a plan that is free at its own times (a time-aware planner's;
    a time-free planner's timing was never checked): on a uniform grid and free there."""
    t = np.asarray(trajectory.t, float)
    if len(t) < 2 or not np.allclose(np.diff(t), t[1] - t[0], rtol=1e-9, atol=1e-12):
        return False
    X = problem.space.project(trajectory.x)
    timed = TimedChecker.for_checker(problem.checker, float(t[1] - t[0]))
    if timed is None:
        return bool(problem.checker.trajectories_free(X[None])[0])
    return bool(timed.trajectories_free(X[None], float(t[0]))[0])


def timed_smoothing(problem, trajectory, rng, options: PostprocessOptions = PostprocessOptions()):
    """(SmoothingResult of method "timed" (``.timed``: the reference), the reference): the planner's
    timed trajectory (full states, uniform step) shortcut in space and time (:mod:`.timed_path`,
    ``options.timed``)."""
    space, spacing, options = problem.space, options.cost_spacing, options.timed
    X = space.project(trajectory.x)
    dt = float(trajectory.t[1] - trajectory.t[0]) if len(trajectory) > 1 else space.dt
    check = TimedCheck(problem.checker, dt, options.margin, options.moving_margin)
    clock = time.perf_counter()
    out, accepted = timed_shortcut(TimedPath(X, float(trajectory.t[0]), dt), check, problem.goal, space.Q,
                                   problem.checker.position_indices, rng=rng, options=options)
    ref = out.reference(space)
    conf = [i for i in range(6) if i < space.nx]
    sm = SmoothingResult(out.states, "timed", path_length(X, conf), path_length(out.states, conf), 0.0, 0.0,
                         options.iterations, accepted, time.perf_counter() - clock, True)
    sm.cost_before, sm.cost_after = resampled_cost(space, X, spacing), resampled_cost(space, out.states, spacing)
    sm.length_before, sm.length_after = path_length(X, [0, 1, 2]), path_length(out.states, [0, 1, 2])
    sm.timed = ref
    return sm, ref
