"""What a mission run records: one :class:`LegResult` per leg (written as ``legs/<leg>/result.json``)
and the :class:`MissionResult` of the whole run (``summary.json``: status, legs, the run's
real-time figures and whether it repeats bit for bit)."""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .scenario import Scenario
from .timeline import Timeline


@dataclass
class LegResult:
    """What one leg did; ``files`` are paths relative to the output folder."""

    index: int
    part: int
    kind: str
    status: str = "pending"            # ok | failed
    reason: str = ""
    t0: float = 0.0                    # start on the mission clock [s]
    duration: float = 0.0              # flown duration [s]
    wall_time_s: float = 0.0
    payload_kg: float = 0.0
    planning: dict = field(default_factory=dict)
    tracking: dict = field(default_factory=dict)
    clearance: dict = field(default_factory=dict)
    keepouts: list = field(default_factory=list)   # names active during the leg
    placement_error_m: float | None = None         # |end-effector - target| at release (to_place)
    grasp_error_m: float | None = None             # |end-effector - pickup| when grasping (grasp)
    replans: list = field(default_factory=list)    # one record per scenario event during the leg (replanning.py)
    files: dict = field(default_factory=dict)

    @property
    def name(self) -> str:
        return f"{self.index:02d}_{self.kind}_part{self.part}"

    def as_dict(self) -> dict:
        d = {k: getattr(self, k) for k in self.__dataclass_fields__}
        d["name"] = self.name
        return d


@dataclass
class MissionResult:
    scenario: Scenario
    tasks: list
    legs: list
    timeline: Timeline
    out_dir: Path
    status: str = "running"            # complete | failed | interrupted
    reason: str = ""
    wall_time_s: float = 0.0
    trajectories: dict = field(default_factory=dict)   # leg name -> {kind: Trajectory}
    waypoints: dict = field(default_factory=dict)      # leg name -> (activation times, re-timing set-points)
    seed: int = 1
    run: dict = field(default_factory=dict)            # pid, host, token, started_at, updated_at (runstate)
    report: str | None = None                          # report.md once written
    resumed_legs: int = 0                              # legs restored from an earlier run
    compute_times: dict = field(default_factory=dict)  # leg name -> (K,) wall time of each control step [s]
    cpu_times: dict = field(default_factory=dict)      # leg name -> (K,) CPU time of each control step [s]
    events: list = field(default_factory=list)         # the scenario events applied: {event, kind, keepout, time_s}

    @property
    def parts_placed(self) -> int:
        return sum(1 for leg in self.legs if leg.kind == "release" and leg.status == "ok")

    def realtime(self) -> dict:
        """Deadline misses and computation times over every flown leg (per leg: ``leg.tracking``)."""
        legs = [leg.tracking.get("realtime") for leg in self.legs if leg.tracking.get("realtime")]
        times = np.concatenate(list(self.compute_times.values())) * 1e3 if self.compute_times else np.zeros(0)
        cpu = np.concatenate(list(self.cpu_times.values())) * 1e3 if self.cpu_times else np.zeros(0)
        rt = self.scenario.controller.realtime
        return {"delay": legs[0]["delay"] if legs else str(rt.delay),
                "deadline_ms": legs[0]["deadline_ms"] if legs else None,
                "misses": sum(d["misses"] for d in legs), "time_guard_steps": sum(d["time_guard_steps"] for d in legs),
                "cpu_misses": sum(d.get("cpu_misses", 0) for d in legs),
                "legs_with_misses": [leg.name for leg in self.legs if (leg.tracking.get("realtime") or {}).get("misses")],
                "compute_ms": _p99_max(times), "cpu_ms": _p99_max(cpu),
                "steps": int(times.size)}

    def reproducible(self) -> dict:
        """Whether every leg's planning and flight depended on nothing but the seed (no wall-clock
        budget bound, no deadline miss, no solver time guard, a fixed computation delay)."""
        planning = all(leg.planning.get("reproducible", False) for leg in self.legs if leg.planning)
        control = all((leg.tracking.get("realtime") or {}).get("reproducible", False)
                      for leg in self.legs if leg.tracking)
        return {"planning": planning, "control": control, "all": planning and control}

    def as_dict(self) -> dict:
        return {"scenario": self.scenario.name, "status": self.status, "reason": self.reason, "seed": self.seed,
                "parts_planned": len(self.tasks), "parts_placed": self.parts_placed,
                "wall_time_s": self.wall_time_s, "mission_time_s": self.timeline.end_time,
                "placement_tolerance_m": self.scenario.checks.placement_tolerance,
                "run": dict(self.run), "report": self.report, "resumed_legs": self.resumed_legs,
                "realtime": self.realtime(), "reproducible": self.reproducible(), "events": list(self.events),
                "replans": self.replans(), "legs": [leg.as_dict() for leg in self.legs]}

    def replans(self) -> list[dict]:
        """Every leg's event records (replanning.py), with the leg's name, in mission order."""
        return [{"leg": leg.name, **r} for leg in self.legs for r in leg.replans]


def _p99_max(ms: np.ndarray) -> dict:
    return {"p99": float(np.percentile(ms, 99)) if ms.size else None, "max": float(ms.max()) if ms.size else None}
