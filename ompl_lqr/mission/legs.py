"""Adapters between the mission and the planning / control packages: the only place that knows
their call signatures, so an API change there touches this file alone.

* :func:`plan_leg`: LQR-RRT* (or any named planner) from start to goal in a leg's scene, then
  shortcut smoothing and LQR re-timing -> planned, smoothed, re-timed trajectories + statistics.
* :func:`manipulation_reference`: a rest-to-rest move (arm joints and/or a short base move) for the
  grasp and release phases, which need no planner.
* :func:`track_leg`: the named controller flies a reference on the nonlinear plant (the robot);
  :class:`ControllerPool` keeps controllers across legs (the NMPC's ``set_keepouts``).
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from ..errors import OmplLqrError, PlanningError
from ..trajectory import Trajectory, untimed_path


@dataclass
class PlannedLeg:
    planned: Trajectory
    smoothed: Trajectory
    retimed: Trajectory
    stats: dict = field(default_factory=dict)   # planning_time_s, tree_size, lqr_cost, smoothing_gain, settling_time_s
    waypoints: np.ndarray | None = None         # the re-timing set-points (M, nx) ...
    waypoint_times: np.ndarray | None = None    # ... and when each became active [s] (Fig. 6)


@dataclass
class TrackedLeg:
    flown: Trajectory
    stats: dict = field(default_factory=dict)   # solve_time_ms {mean, p95, max}, status counts, errors
    log: object = None                          # the simulator's SimulationLog (saved next to flown.npz)


# ---------------------------------------------------------------------------- planning
def plan_leg(robot, scene, settings, *, seed: int, start_time: float = 0.0, start=None) -> PlannedLeg:
    """Plan, smooth and re-time the base motion of one leg in ``scene`` (a :class:`~ompl_lqr.scene.Scene`
    whose start/goal are the leg's; the arm is held at the start's joints). ``settings``: the
    scenario's PlannerSettings; ``seed``: the smoother's random stream (the post-processing is
    reproducible); ``start_time``: the leg clock when the robot is at the scene's start (a replan in
    flight: the re-timed trajectory starts then); ``start``: a full robot state to start from instead
    of the scene's (an so3 mission's: in the chart ``from_scene`` centres). Every trajectory has the robot's full state
    (:func:`~ompl_lqr.trajectory.untimed_path`)."""
    from ..planning.postprocess import postprocess
    from ..planning.problem import PlanningProblem

    lay = robot.layout
    options = dict(settings.options)
    problem = PlanningProblem.from_scene(scene, robot, planned="base", start_time=start_time, start=start,
                                       **options.pop("problem", {}))
    params = options.pop("params", {})
    budget, iterations, spent, counted, stops = settings.time_per_leg, settings.iterations_per_leg, 0.0, 0, []
    for attempt in range(settings.retries + 1):
        result = problem.solve(settings.name, time=budget, iterations=iterations, **params)
        spent += result.planning_time
        counted += result.iterations
        stops.append(result.stopped_by)
        if result.solved and result.exact:
            break
        budget *= 2.0
        iterations = None if iterations is None else 2 * iterations
    else:
        raise PlanningError(f"planner {settings.name} found no exact solution in {settings.retries + 1} attempts "
                            f"({spent:.1f} s, {counted} iterations; last: {result.status}, tree of "
                            f"{result.tree_size} states)")
    states = np.asarray(result.states, dtype=float)
    meta = {"robot": robot.name, "scene": scene.name, "planner": settings.name}
    full = problem.space.state_map
    planned = result.trajectory if result.trajectory is not None else untimed_path(states, full, "planned", meta, lay)
    planned.meta.update(meta, kind="planned")
    goal = problem.goal  # the planner stops within its goal tolerance (~3 cm): end the path on the goal itself
    if np.linalg.norm(states[-1] - goal) > 1e-9:
        states = np.vstack([states, goal])
    out = postprocess(problem, states, rng=np.random.default_rng(seed), options=_postprocess_options(settings))
    retime = out.retiming
    if not retime.reached:
        raise PlanningError(f"LQR re-timing did not reach the goal ({retime.status} after {retime.steps} steps)")
    path = out.smoothing.path
    smoothed = untimed_path(path, full, "smoothed", meta, lay)
    retimed = retime.trajectory
    retimed.meta.update(meta, kind="retimed", state_names=lay.state_names(), input_names=lay.input_names())
    stats = {"planner": settings.name, "status": result.status, "planning_time_s": spent, "attempts": attempt + 1,
             "iterations": counted, "stopped_by": stops, "reproducible": "time" not in stops,
             "tree_size": int(result.tree_size), "lqr_cost": float(result.cost),
             "smoothing_gain": float(out.smoothing.length_gain), "smoother": out.smoothing.method,
             "settling_time_s": float(retime.settling_time), "retimed_duration_s": retimed.duration,
             "retime_min_clearance_m": float(retime.min_clearance), "retiming_attempts": int(retime.attempts),
             "postprocess_s": float(out.costs.get("postprocess_seconds", np.nan)), "waypoints": int(len(path))}
    return PlannedLeg(planned, smoothed, retimed, stats, retime.waypoints, retime.waypoint_times)


def _postprocess_options(settings):
    """The planning package's post-processing defaults, with the scenario's smoothing switch and
    re-timing step / tolerances."""
    from dataclasses import replace

    from ..planning.postprocess import PostprocessOptions

    default = PostprocessOptions()
    rt = settings.retime
    return replace(default, smoother=default.smoother if settings.smoothing else "none", tracker_h=rt.dt,
                   retiming=replace(default.retiming, advance_tol=rt.advance_tol, final_tol=rt.final_tol))


# ---------------------------------------------------------------------------- control
def manipulation_reference(robot, start, goal, duration: float, dt: float) -> Trajectory:
    """A smooth rest-to-rest move of every coordinate from ``start`` to ``goal`` (full states)."""
    from ..control.reference import rest_to_rest_reference

    ref = rest_to_rest_reference(robot, _at_rest(robot, start), _at_rest(robot, goal), duration, dt=min(dt, 0.05))
    ref.meta.update(kind="retimed", source="manipulation")
    return ref


def track_leg(robot, reference: Trajectory, x0, keepouts, settings, *, joint_targets=None,
              controllers: "ControllerPool | None" = None, plant=None, faults=None, until: float | None = None,
              u0=None) -> TrackedLeg:
    """Fly ``reference`` from ``x0`` with the controller named in ``settings`` (ControllerSettings);
    the MPCs get the active keep-outs as ellipsoids (the cube by its enclosing ellipsoid).
    ``controllers``: reuse controllers across legs (:class:`ControllerPool`); default: build one.
    ``settings.realtime``: the computation delay (the controller is delay-compensated to match),
    the deadline and the time budgets (:mod:`ompl_lqr.control.realtime`). ``plant``: the simulated
    robot (default ``robot``, the controller's model; another one for a model mismatch);
    ``faults``: a :class:`~ompl_lqr.control.faults.FaultPlan` for this flight. ``until``: fly only
    up to this time of the reference's clock (a piece of a leg split at an event, :mod:`.replanning`;
    default: the reference's end + ``settings.settle_time``); ``u0``: the input acting at the start
    (default zero: legs start from a hover; a piece in flight passes the last input flown)."""
    from ..control.realtime import compensated
    from ..control.reference import full_state_reference
    from ..control.simulator import simulate

    reference = full_state_reference(reference, robot, joint_targets)
    start = time.perf_counter()
    controller, reused = (controllers or ControllerPool()).get(robot, keepouts, settings)
    build = time.perf_counter() - start
    delay, deadline = realtime_model(settings)
    flying = compensated(faults.wrap(controller) if faults is not None else controller, robot, delay, settings.dt)
    log = simulate(robot if plant is None else plant, flying, reference, x0,
                   duration=(reference.duration + settings.settle_time) if until is None else until - reference.t[0],
                   keepouts=keepouts.ellipsoids if len(keepouts.ellipsoids) else None, delay=delay,
                   deadline=deadline, faults=faults, u0=np.zeros(robot.nu) if u0 is None else u0)
    return TrackedLeg(log.to_trajectory(), tracking_stats(log, settings, build, reused), log)


def tracking_stats(log, settings, build: float, reused: bool) -> dict:
    """A leg's tracking statistics from its simulation log (the whole leg's, pieces joined)."""
    summary = log.summary()
    stats = {"controller": settings.name, "build_time_s": build, "reused": reused, "steps": summary["steps"],
             "solve_time_ms": summary["solve_time_ms"], "status_counts": summary["status_counts"],
             "position_error_m": summary["position_error_m"], "realtime": summary["realtime"],
             "flag_counts": summary["flag_counts"]}
    if "faults" in summary:
        stats["faults"] = summary["faults"]
    return stats


def realtime_model(settings):
    """(ComputationDelay or None, deadline [s]) of a ControllerSettings' ``realtime`` entry."""
    from ..control.realtime import ComputationDelay

    rt = settings.realtime
    delay = ComputationDelay.parse(str(rt.delay)) if isinstance(rt.delay, str) else ComputationDelay("fixed", rt.delay)
    return delay, rt.deadline if rt.deadline is not None else settings.dt


class ControllerPool:
    """Controllers kept across legs. A controller with ``set_keepouts`` (the NMPC) is built once with
    ``max_keepouts`` slots and gets each leg's keep-outs swapped in: once for all payloads when the
    payload is a parameter of its model (``payload_is_parameter``, the PANOC ``nmpc``: it reads
    ``robot.payload`` at ``reset``), else once per payload (its model has the mass built in); the
    same for an so3 robot's chart centre, re-centred every leg (``chart_is_parameter``: the PANOC
    ``nmpc`` reads it at ``reset``; else one controller per chart). A controller without
    ``set_keepouts`` is rebuilt for every leg (the fallback).

    ``max_keepouts``: slots to preallocate (the mission's final keep-out count), so swapping never
    rebuilds the solver."""

    def __init__(self, max_keepouts: int | None = None):
        self.max_keepouts = max_keepouts
        self._built: dict = {}

    def get(self, robot, keepouts, settings) -> tuple[object, bool]:
        """(controller ready for ``keepouts``, whether it was reused)."""
        ellipsoids = keepouts.as_ellipsoids() if len(keepouts.names) else None
        payload = round(float(robot.payload), 9)
        chart = tuple(np.round(robot.chart_centre, 12).ravel()) if robot.attitude_form == "so3" else None
        form = robot.attitude_form            # (an Euler model never flies an so3 robot, nor back)
        for key in ((settings.name, form, p, c) for p in (None, payload) for c in (None, chart)):
            cached = self._built.get(key)
            if cached is not None:
                cached.set_keepouts(ellipsoids)
                return cached, True
        controller = self._make(robot, ellipsoids, settings)
        if hasattr(controller, "set_keepouts"):
            self._built[(settings.name, form, None if getattr(controller, "payload_is_parameter", False) else payload,
                         None if getattr(controller, "chart_is_parameter", False) else chart)] = controller
        return controller, False

    def _make(self, robot, ellipsoids, settings):
        from ..control import make_controller
        from ..control.nmpc_solvers import merge_options
        from ..control.realtime import realtime_settings

        options = dict(settings.options)
        if settings.realtime.budgets:       # iteration caps and the wall-clock guard; the scenario's options win
            budget = realtime_settings(settings.name, realtime_model(settings)[1])
            if not settings.realtime.guard:
                budget.pop("max_time", None)
            options = merge_options(budget, options)
        if settings.name != "lqr":
            options.setdefault("horizon", settings.horizon)
            options.setdefault("keepouts", ellipsoids)
            if self.max_keepouts:
                options.setdefault("max_keepouts", self.max_keepouts)
        without_slots = {k: v for k, v in options.items() if k != "max_keepouts"}
        for attempt in (options, without_slots):
            try:
                return make_controller(settings.name, robot, dt=settings.dt, **attempt)
            except TypeError as exc:  # an option the controller does not take
                error = exc
                if "max_keepouts" not in str(exc) or attempt is without_slots:
                    break
        raise OmplLqrError(f"controller {settings.name!r}: {error}") from None


def _at_rest(robot, x) -> np.ndarray:
    x = np.array(x, dtype=float)
    x[robot.layout.rates] = 0.0
    return x
