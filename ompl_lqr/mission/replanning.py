"""In-flight replanning: a leg flown in pieces split at the scenario's events (:mod:`.events`).

At an event (leg clock ``te``) the keep-outs change. The rest of the current reference is checked
at its own times against the new keep-outs (the scene's clearance rule, the planning ball: what it
was planned to; then the hold at its end while keep-outs still move; and the arm links and the
carried part, by the check a flown leg is accepted with). If it is still free the
flight goes on (the MPCs get the new keep-outs). If not, the robot replans while it keeps flying:

1. predict the state at ``te + B`` (``B`` = ``replanning.budget`` seconds) by flying the current
   reference on the controller's model (the robot model, no faults) from the state at ``te``;
2. plan from that state and time with ``replanning.iterations`` planner iterations (reproducible;
   the seed derives from the mission seed, the leg and the attempt), smooth and re-time from it;
3. fly the old reference on the plant until ``te + B``, then the new one: the references are
   spliced at ``te + B`` (the flown path has no stop).

A failed attempt has used its budget: the robot has flown on meanwhile, and the next attempt plans
from ``te + B`` with twice the budget and iterations. After ``retries`` the robot stops (holds
where it is for ``hover_time``) and plans from the state predicted at the end of the hover with the
leg's own planning budget; that is reported as ``fallback: hover``. An event that comes during an
attempt's budget reaches the controller at its own time (the MPCs hold its keep-out from then on)
and counts in the leg's clearance check from then; the reference is checked and replanned for it
after that attempt (:meth:`LegFlight._piece`). Each event gives one record
(:func:`fly_leg` ``replans``): time, whether the old reference was still free, the attempts
(predicted start, budget in seconds and iterations, planner wall time, success).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..control.simulation_log import SimulationLog
from ..errors import OmplLqrError, PlanningError
from ..scene.clearance import polyline_clearance
from ..scene.moving import hold_values, split_moving
from ..trajectory import Trajectory
from .acceptance import flown_clearance
from .events import apply_event, shifted
from .legs import TrackedLeg, tracking_stats


@dataclass
class Flight:
    """A leg flown in pieces: the joined log and flown trajectory, each piece's flown trajectory
    with the keep-outs (leg clock) active while it flew, the keep-outs after the leg (mission
    clock), the replan records and the spliced reference (None when nothing was replanned)."""

    tracked: TrackedLeg
    pieces: list = field(default_factory=list)          # (flown Trajectory, KeepOuts on the leg clock)
    keep: object = None
    replans: list = field(default_factory=list)
    reference: Trajectory | None = None
    new_references: list = field(default_factory=list)  # every re-timed reference planned in flight


class LegFlight:
    """Flies one leg of ``mission`` (an :class:`~.assembly.AssemblyMission`: its ``track``, ``plan``,
    ``events``, ``_leg_scene``) through the events still to come, from leg start ``t0`` (mission
    clock). A replan needs the leg's ``goal``, arm ``joints``, ``held`` (state, leg-clock keep-outs)
    -> the carried part's keep-outs, and the flight's ``faults``; ``planned``: False for a
    manipulation leg (no planner: events are applied, nothing is replanned)."""

    def __init__(self, mission, leg, *, t0: float, goal, joints, held, faults, planned: bool):
        self.mission, self.leg, self.t0 = mission, leg, float(t0)
        self.goal, self.joints, self.held, self.faults, self.planned = goal, joints, held, faults, planned
        sc = mission.scenario
        self.settings, self.replanning = sc.controller, sc.replanning
        self.logs, self.pieces, self.replans, self.new_references, self.stats = [], [], [], [], []
        self.u = None

    # ------------------------------------------------------------------ the loop
    def fly(self, reference: Trajectory, x, keep) -> Flight:
        """Fly ``reference`` from ``x`` (leg clock), ``keep``: the mission-clock keep-outs at the start."""
        mission, settle = self.mission, self.settings.settle_time
        t, ref, spliced = float(reference.t[0]), reference, False
        while True:
            end = float(ref.t[-1]) + settle
            upcoming = mission.events.due(self.t0 + end - 1e-9)
            if not upcoming:
                x = self._piece(ref, x, keep, t, end)
                break
            i, ev, at = upcoming[0]
            te = max(self._on_grid(at - self.t0), t)
            if te > t + 1e-9:
                x = self._piece(ref, x, keep, t, te)
            t = te
            keep = mission.events.apply(keep, i, ev, self.t0 + te)
            record = {"event": i, "kind": ev.kind, "keepout": ev.keepout.name, "time_s": self.t0 + te,
                      "leg_time_s": te}
            self.replans.append(record)
            local = shifted(keep, -self.t0)
            free = self.planned and reference_free(ref, te, self._scene(x, local).keepouts) \
                and self._bodies_clear(ref, te, local)
            record["reference_free"] = bool(free) if self.planned else None
            if not self.planned:
                record.update(replanned=False, reason="a manipulation leg (no planner): flown on with the new keep-outs")
                continue
            if free:
                record.update(replanned=False, reason="the rest of the reference is still free")
                continue
            ref, x, t = self._replan(record, ref, x, keep, t)
            spliced = True
        log = join_logs(self.logs)
        first = self.stats[0]                # the controller was built (or reused) for the first piece
        stats = tracking_stats(log, self.settings, first.get("build_time_s", 0.0), first.get("reused", False))
        tracked = TrackedLeg(log.to_trajectory(), {**stats, "pieces": len(self.logs)}, log)
        return Flight(tracked, self.pieces, keep, self.replans, ref if spliced else None, self.new_references)

    def _replan(self, record: dict, ref: Trajectory, x, keep, t: float):
        """Attempts (see the module doc) from leg time ``t``; returns (spliced reference, state, time)."""
        rp, sc = self.replanning, self.mission.scenario
        attempts = record.setdefault("attempts", [])
        plans = [(rp.budget * 2**k, rp.iterations * 2**k, False) for k in range(rp.retries + 1)]
        plans.append((rp.hover_time, None, True))
        for k, (budget, iterations, hover) in enumerate(plans):
            meanwhile = hold_reference(x, t, budget, self.mission.robot) if hover else ref
            tp = t + self._on_grid(budget)
            x_pred = self._predict(meanwhile, x, keep, t, tp)
            settings = _budgeted(sc.planner, iterations)
            entry = {"attempt": k, "start_time_s": self.t0 + t, "budget_s": budget, "iterations": iterations,
                     "mode": "hover" if hover else "in_flight",
                     "predicted_start": np.round(x_pred[:3], 4).tolist(),
                     "predicted_speed_m_s": float(np.linalg.norm(x_pred[self.mission.robot.layout.linear_velocity]))}
            attempts.append(entry)
            try:
                planned = self._plan(x_pred, keep, tp, settings, k)
            except OmplLqrError as exc:
                entry.update(success=False, reason=f"{type(exc).__name__}: {exc}")
                x, t = self._piece(meanwhile, x, keep, t, tp), tp    # the budget is spent: flown on meanwhile
                continue
            entry.update(success=True, planner_seconds=planned.stats["planning_time_s"],
                         planner_iterations=planned.stats["iterations"],
                         within_budget=bool(planned.stats["planning_time_s"] <= budget))
            x = self._piece(meanwhile, x, keep, t, tp)
            self.new_references.append(planned.retimed)
            record.update(replanned=True, fallback="hover" if hover else None, success=True,
                          splice_time_s=self.t0 + tp, reason="the rest of the reference was blocked")
            return splice(meanwhile, planned.retimed, tp), x, tp
        record.update(replanned=False, success=False, reason="every attempt failed (hover fallback included)")
        raise PlanningError(f"replanning after event {record['event']} ({record['kind']} of "
                            f"{record['keepout']!r} at t = {record['time_s']:.1f} s) failed: "
                            f"{attempts[-1].get('reason', '')}")

    def _on_grid(self, t: float) -> float:
        """``t`` rounded up to the control grid (pieces start and end on control steps)."""
        dt = self.settings.dt
        return dt * math.ceil(t / dt - 1e-9)

    # ------------------------------------------------------------------ pieces
    def _piece(self, ref: Trajectory, x, keep, t: float, until: float):
        """Fly ``ref`` on the plant from ``x`` at ``t`` to ``until``. An event that comes in between
        (inside a replanning attempt's budget) reaches the controller at its own time: the piece is
        flown in parts, each with the keep-outs known at its start, and the leg's clearance check
        counts the event from then on. Checking the reference against it, and replanning for it,
        waits for the attempt's end (the loop in :meth:`fly` applies it then)."""
        for i, ev, at in self.mission.events.due(self.t0 + until - 1e-9):
            te = at - self.t0
            if te > t + 1e-9:
                x, t = self._flown_part(ref, x, keep, t, te), te
            keep = apply_event(keep, ev, at, i)
        return self._flown_part(ref, x, keep, t, until)

    def _flown_part(self, ref: Trajectory, x, keep, t: float, until: float):
        m, local = self.mission, shifted(keep, -self.t0)
        tracked = m.track(m.robot, cut(ref, t), x, local, self.settings, joint_targets=self.joints, plant=m.plant,
                          faults=self.faults, until=until, u0=self.u)
        self.logs.append(tracked.log)
        self.stats.append(tracked.stats)
        self.pieces.append((tracked.flown, local))
        self.u = tracked.log.u[-1].copy() if tracked.log.steps else self.u
        return tracked.flown.x[-1].copy()

    def _predict(self, ref: Trajectory, x, keep, t: float, until: float) -> np.ndarray:
        """The state at ``until`` flying ``ref`` on the controller's model (what the robot can know)."""
        m = self.mission
        tracked = m.track(m.robot, cut(ref, t), x, shifted(keep, -self.t0), self.settings, joint_targets=self.joints,
                          plant=m.robot, faults=None, until=until, u0=self.u)
        return tracked.flown.x[-1].copy()

    def _bodies_clear(self, ref: Trajectory, t: float, local) -> bool:
        """The rest of ``ref`` from ``t`` keeps the arm links and the carried part clear of ``local``
        (the check a flown leg is accepted by, mission/acceptance.py); the base ball is
        :func:`reference_free`'s, with the planning margin and the hold at the end."""
        m = self.mission
        carried = m.scenario.part.semi_axes if getattr(self.leg, "kind", None) == "to_place" else None
        return flown_clearance(cut(ref, t), local, m.scenario.checks.clearance_step, m.robot.layout.position,
                               robot=m.robot, bodies=getattr(m, "bodies", None), carried=carried).ok

    def _scene(self, x, local, name: str | None = None):
        return self.mission._leg_scene(self.leg, x, self.goal, local, held=self.held(x, local), file=name)

    def _plan(self, x_pred, keep, tp: float, settings, attempt: int):
        m = self.mission
        local = shifted(keep, -self.t0)
        scene = self._scene(x_pred, local, f"replan{len(self.new_references)}_{attempt}_scene.yaml")
        seed = m.seed * 1000 + self.leg.index + 100_000 * (len(self.replans) * 10 + attempt + 1)
        return m.plan(m.robot, scene, settings, seed=seed, start_time=tp)


def _budgeted(planner, iterations):
    """The leg's planner settings with one attempt of ``iterations`` (None: the leg's own budget)."""
    if iterations is None:
        return planner
    return planner.model_copy(update={"iterations_per_leg": int(iterations), "retries": 0})


# ---------------------------------------------------------------------------- references
def reference_free(ref: Trajectory, t: float, keepouts, position=slice(0, 3)) -> bool:
    """True when ``ref`` from time ``t`` on, at its own times, and then holding at its end while
    keep-outs still move, stays clear of ``keepouts`` (the clearance rule of scene/clearance.py)."""
    rest = cut(ref, t)
    report = polyline_clearance(rest.x[:, position], keepouts, rest.t)
    if not report.ok:
        return False
    _, moving = split_moving(keepouts)
    return bool(hold_values(moving, rest.x[-1, position], rest.t[-1])[0] >= 0.0)


def cut(ref: Trajectory, t: float) -> Trajectory:
    """``ref`` from time ``t`` on (the state there interpolated, the input held); past its end, a
    hold of its last state."""
    later = ref.t > t + 1e-9
    if not later.any():
        x = ref.x[-1]
        return Trajectory(np.array([t, t + 1.0]), np.stack([x, x]), np.zeros((2, ref.u.shape[1])), dict(ref.meta))
    t_rows = np.r_[t, ref.t[later]]
    x_rows = np.vstack([ref.state_at(t), ref.x[later]])
    u_rows = np.vstack([ref.input_at(t), ref.u[later]])
    return Trajectory(t_rows, x_rows, u_rows, dict(ref.meta))


def splice(old: Trajectory, new: Trajectory, t: float) -> Trajectory:
    """``old`` before ``t``, ``new`` from ``t`` on (``new`` starts at ``t``): the reference flown."""
    before = old.t < t - 1e-9
    meta = {**old.meta, "spliced_at": [*old.meta.get("spliced_at", []), float(t)]}
    return Trajectory(np.r_[old.t[before], new.t], np.vstack([old.x[before], new.x]),
                      np.vstack([old.u[before], new.u]), meta)


def hold_reference(x, t: float, duration: float, robot) -> Trajectory:
    """Hold the position and attitude of ``x`` at rest from ``t`` for ``duration`` (the stop)."""
    held = np.array(x, dtype=float)
    held[robot.layout.rates] = 0.0
    return Trajectory(np.array([t, t + duration]), np.stack([held, held]), np.zeros((2, robot.nu)),
                      {"kind": "retimed", "source": "hover"})


def join_logs(logs: list[SimulationLog]) -> SimulationLog:
    """One log of consecutive pieces (each starts where the one before ended: its first sample is
    dropped)."""
    if len(logs) == 1:
        return logs[0]
    first = logs[0]
    samples = lambda name: np.concatenate([getattr(first, name)] + [getattr(g, name)[1:] for g in logs[1:]])
    steps = lambda name: np.concatenate([getattr(g, name) for g in logs])
    listed = lambda name: [v for g in logs for v in getattr(g, name)]

    def named(name):
        keys = sorted({k for g in logs for k in getattr(g, name)})
        return {k: np.concatenate([getattr(g, name).get(k, np.full(g.steps, np.nan)) for g in logs]) for k in keys}

    optional = {name: steps(name) if all(getattr(g, name) is not None for g in logs) else None
                for name in ("compute_time", "cpu_time")}
    return SimulationLog(first.controller, samples("t"), samples("x"), steps("u"), steps("u_commanded"),
                         samples("x_reference"), steps("solve_time"), steps("iterations"), listed("status"),
                         listed("flags"), listed("messages"), named("constraints"), samples("keepout_margin"),
                         {**first.meta, "pieces": len(logs)}, named("timings"), **optional)
