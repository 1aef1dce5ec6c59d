"""Scenario events: what changes in the world while the mission flies (``events:`` in the scenario).

    events:
      - {at: 13.0, kind: appear, keepout: {name: debris, center: [0.5, 0.0, 0.0], semi_axes: [0.06, 0.06, 0.06]}}
      - {at: 46.0, kind: drift, keepout: {name: debris, velocity: [-0.04, -0.02, 0.0], duration: 8.0}}
    replanning: {budget: 1.0, iterations: 300, retries: 1, hover_time: 3.0}

* ``appear``: a new ellipsoidal keep-out (``center``, ``semi_axes``, optional ``rpy``: a part's
  shape, grown by the same safety factor and ball) exists from mission time ``at`` on.
* ``leg`` (optional): ``at`` counts from the start of that leg (0-based, 4 per part: to_printer,
  grasp, to_place, release) instead of the mission's start, so an event stays in its phase when
  the legs before it take longer.
* ``drift``: the named keep-out (an earlier ``appear``'s, or a placed part ``part_<i>``) starts to
  move at ``at`` with ``velocity`` [m/s] for ``duration`` [s], then stands still where it got to.

Times are on the mission clock [s]. The mission keeps its keep-outs on that clock; a leg is flown
on its own clock (0 at its start), so its keep-outs are the mission's :func:`shifted` by the leg's
start. What the mission does at an event is :mod:`.replanning`'s.
"""
from __future__ import annotations

import math
from typing import Annotated, Literal

import numpy as np
from pydantic import Field

from ..errors import InputError
from ..scene import EllipsoidSet, KeepOuts, ellipsoid_matrix
from ..scene.ellipsoid import Motion
from ..scene.schema import NonNegative, Positive, PositiveVec3, Spec, Vec3

KINDS = ("appear", "drift")
RESERVED = ("printer",)


class KeepoutChange(Spec):
    """The keep-out an event concerns: ``name``; for ``appear`` its ``center`` and ``semi_axes``
    (+ ``rpy``); for ``drift`` its ``velocity`` and ``duration``."""

    name: str
    center: Vec3 | None = None
    semi_axes: PositiveVec3 | None = None
    rpy: Vec3 = (0.0, 0.0, 0.0)
    velocity: Vec3 | None = None
    duration: Positive | None = None


class EventSpec(Spec):
    at: NonNegative                     # mission time [s], or seconds into leg ``leg`` when given
    leg: Annotated[int, Field(ge=0)] | None = None
    kind: Literal["appear", "drift"]
    keepout: KeepoutChange


class ReplanningSettings(Spec):
    """How the robot replans in flight: the planner gets ``budget`` seconds of mission time (the
    robot flies the old reference meanwhile and plans from the state predicted at their end) and
    ``iterations`` planner iterations (reproducible); a failed attempt is retried ``retries`` times
    with twice the budget and iterations; then the robot stops (holds where it is for
    ``hover_time`` s) and plans from rest with the leg's planning budget."""

    budget: Positive = 1.0
    iterations: Annotated[int, Field(ge=1, le=1_000_000)] = 300
    retries: Annotated[int, Field(ge=0, le=4)] = 1
    hover_time: Positive = 3.0


# ---------------------------------------------------------------------------- checks at load time
def check_events(events, n_parts: int) -> None:
    """InputError naming ``events[i].<field>`` when an event cannot work: the fields its kind needs
    (and only those), a leg the mission does not have, a new name that clashes, a drift of a
    keep-out that no earlier entry makes (events are applied in time order; list an appear before
    the drifts of its keep-out)."""
    known = {f"part_{i}" for i in range(n_parts)}
    for i, ev in enumerate(events):
        field, k = f"events[{i}]", ev.keepout
        if ev.leg is not None and ev.leg >= 4 * n_parts:
            raise InputError(f"{field}.leg", ev.leg, f"the mission has {4 * n_parts} legs (0..{4 * n_parts - 1})")
        needed, unused = (("center", "semi_axes"), ("velocity", "duration")) if ev.kind == "appear" else \
            (("velocity", "duration"), ("center", "semi_axes"))
        for name in needed:
            if getattr(k, name) is None:
                raise InputError(f"{field}.keepout.{name}", None, f"a {ev.kind} event needs it")
        for name in unused:
            if getattr(k, name) is not None:
                raise InputError(f"{field}.keepout.{name}", getattr(k, name), f"not used by a {ev.kind} event")
        if ev.kind == "appear":
            if k.name in known or k.name in RESERVED:
                raise InputError(f"{field}.keepout.name", k.name, "already names a keep-out (parts are part_<i>)")
            known.add(k.name)
        elif k.name not in known:
            raise InputError(f"{field}.keepout.name", k.name, "no earlier appear event and no part of that name "
                                                              f"(known: {', '.join(sorted(known)) or 'none'})")


# ---------------------------------------------------------------------------- the mission's schedule
class EventSchedule:
    """The scenario's events during one run: which are applied, when each leg started (for
    leg-relative events), and the log of what was applied when (``log``: {event, kind, keepout,
    time_s}). Event times are rounded up to the control grid ``dt`` (a flight is split there)."""

    def __init__(self, events, dt: float, log: list | None = None):
        self.events, self.dt = list(events), float(dt)
        self.applied: set[int] = set()
        self.leg_starts: dict[int, float] = {}
        self.log = [] if log is None else log

    @property
    def pending(self) -> bool:
        return len(self.applied) < len(self.events)

    def start_leg(self, index: int, t0: float) -> None:
        self.leg_starts[index] = float(t0)

    def due(self, before: float) -> list[tuple[int, EventSpec, float]]:
        """(index, event, mission time) of the events not applied yet that happen before ``before``,
        in time order."""
        times = [(i, ev, event_time(ev, self.leg_starts)) for i, ev in enumerate(self.events) if i not in self.applied]
        due = [(i, ev, self.dt * math.ceil(at / self.dt - 1e-9)) for i, ev, at in times if math.isfinite(at)]
        return sorted((d for d in due if d[2] < before), key=lambda d: (d[2], d[0]))

    def apply(self, keep: KeepOuts, index: int, event: EventSpec, at: float) -> KeepOuts:
        """``keep`` after event ``index`` at mission time ``at`` (logged)."""
        keep = apply_event(keep, event, at, index)
        self.applied.add(index)
        self.log.append({"event": index, "kind": event.kind, "keepout": event.keepout.name, "time_s": at})
        return keep

    def up_to(self, keep: KeepOuts, t: float) -> KeepOuts:
        """``keep`` with every event due by ``t`` applied, and the drifts ended by then made static."""
        for i, ev, at in self.due(t + 1e-9):
            keep = self.apply(keep, i, ev, at)
        return settled(keep, t)


# ---------------------------------------------------------------------------- applying them
def apply_event(keep: KeepOuts, event: EventSpec, at: float, index: int = 0) -> KeepOuts:
    """The keep-outs (mission clock) after ``event`` at mission time ``at``. A drift of a keep-out
    not there then (a part not placed yet) is an InputError naming ``events[index].keepout.name``."""
    k = event.keepout
    if event.kind == "appear":
        return keep.with_part(k.center, ellipsoid_matrix(k.semi_axes, k.rpy), name=k.name)
    if k.name not in keep.physical.names:
        raise InputError(f"events[{index}].keepout.name", k.name,
                         f"no such keep-out at t = {at:g} s (active: {', '.join(keep.names)})")
    i = keep.physical.names.index(k.name)
    start = keep.physical.centers_at(at)[0, i] if keep.physical.has_motion else keep.physical.centers[i]
    motion = Motion(np.array([at, at + k.duration]),
                    np.stack([np.zeros(3), np.asarray(k.velocity, float) * k.duration]))
    moved = _moved(keep.ellipsoids, i, start, motion)
    return KeepOuts(_moved(keep.physical, i, start, motion), moved, keep.meshes, keep.inflation)


def shifted(keep: KeepOuts, dt: float) -> KeepOuts:
    """The same keep-outs on a clock ``dt`` later (a motion at mission time T is at T + dt)."""
    if not keep.ellipsoids.has_motion or dt == 0.0:
        return keep
    return KeepOuts(_retimed(keep.physical, dt), _retimed(keep.ellipsoids, dt), keep.meshes, keep.inflation)


def settled(keep: KeepOuts, t: float) -> KeepOuts:
    """The keep-outs whose drift has ended by ``t`` made static where they stopped (planning and
    checks among static keep-outs are cheaper)."""
    ells = keep.physical
    done = [i for i, m in enumerate(ells.motions) if m is not None and not m.extrapolate and m.end_time <= t]
    if not done:
        return keep
    phys, infl = keep.physical, keep.ellipsoids
    for i in done:
        end = ells.centers_at(ells.motions[i].end_time)[0, i]
        phys, infl = _moved(phys, i, end, None), _moved(infl, i, end, None)
    return KeepOuts(phys, infl, keep.meshes, keep.inflation)


def event_time(event: EventSpec, leg_starts: dict) -> float:
    """When ``event`` happens on the mission clock (``leg_starts``: leg index -> its start so far;
    inf for an event of a leg not started yet)."""
    if event.leg is None:
        return float(event.at)
    return leg_starts[event.leg] + float(event.at) if event.leg in leg_starts else float("inf")


def motion_doc(motion: Motion | None) -> dict | None:
    """A :class:`Motion` as a scene file's ``motion:`` entry (None when standing)."""
    if motion is None:
        return None
    return {"times": motion.times.tolist(), "offsets": motion.offsets.tolist(), "extrapolate": bool(motion.extrapolate)}


def _moved(ells: EllipsoidSet, i: int, center, motion: Motion | None) -> EllipsoidSet:
    centers = ells.centers.copy()
    centers[i] = center
    motions = list(ells.motions) if ells.motions else [None] * len(ells)
    motions[i] = motion
    return EllipsoidSet(centers, ells.P, ells.names, tuple(motions))


def _retimed(ells: EllipsoidSet, dt: float) -> EllipsoidSet:
    motions = tuple(None if m is None else Motion(m.times + dt, m.offsets, m.extrapolate) for m in ells.motions)
    return EllipsoidSet(ells.centers, ells.P, ells.names, motions)
