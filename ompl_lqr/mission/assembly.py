"""The on-orbit assembly mission (paper, "Simulation Results"): a sequence of legs over a growing
set of keep-outs.

For each part i (poses from :meth:`Scenario.tasks`):

1. ``to_printer``: plan the base from where the robot is to the pickup pose (LQR-RRT*, shortcut
   smoothing, LQR re-timing), fly it with the controller, arm retracted (0 rad);
2. ``grasp``: at the printer the arm moves to the grasp angle (pi/4); when it arrives the part is
   attached: ``robot.set_payload(part.mass)``;
3. ``to_place``: plan and fly to the place pose with the part held (arm at pi/4);
4. ``release``: the part is released (``set_payload(0)``) where the end-effector is, the arm
   retracts while the base backs off; from then on the part is a keep-out for every later leg.

Every leg's trajectories and result are written as the leg finishes (atomically), so a failed or
interrupted mission leaves every finished leg on disk. A leg fails (and the mission stops) when
planning or control raises, when its flown path touches an active keep-out, or when a part ends
farther than ``checks.placement_tolerance`` from its target.
"""
from __future__ import annotations

import logging
import time
from dataclasses import dataclass, field
from functools import partial
from pathlib import Path
from typing import Callable

import numpy as np
import yaml

from ..atomic import write_json, write_text
from ..errors import OmplLqrError
from ..model import RobotModel
from ..scene import KeepOuts, Scene
from . import legs as adapters
from .acceptance import RobotBodies, flown_clearance
from .margins import distinct_offsets, held_part_obstacles
from .scenario import PartTask, Scenario
from .timeline import PartEvents, Timeline

log = logging.getLogger(__name__)
KINDS = ("to_printer", "grasp", "to_place", "release")
PLANNED_KINDS = ("to_printer", "to_place")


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

    @property
    def parts_placed(self) -> int:
        return sum(1 for leg in self.legs if leg.kind == "release" and leg.status == "ok")

    def as_dict(self) -> dict:
        return {"scenario": self.scenario.name, "status": self.status, "reason": self.reason,
                "parts_planned": len(self.tasks), "parts_placed": self.parts_placed,
                "wall_time_s": self.wall_time_s, "mission_time_s": self.timeline.end_time,
                "placement_tolerance_m": self.scenario.checks.placement_tolerance,
                "legs": [leg.as_dict() for leg in self.legs]}


class AssemblyMission:
    """Runs a :class:`Scenario` leg by leg. ``planner`` and ``tracker`` default to the adapters of
    :mod:`ompl_lqr.mission.legs` (tests inject stand-ins with the same signatures)."""

    def __init__(self, scenario: Scenario, out_dir: str | Path, *, robot: RobotModel | None = None,
                 seed: int = 1, planner: Callable = adapters.plan_leg, tracker: Callable | None = None,
                 progress: bool = True):
        self.scenario = scenario
        self.out_dir = Path(out_dir)
        self.robot = robot if robot is not None else RobotModel.load(scenario.robot)
        self.seed = int(seed)
        self.plan = planner
        # one controller per payload, keep-outs swapped per leg (slots for every part + the printer)
        pool = adapters.ControllerPool(max_keepouts=len(scenario.targets()) + 1)
        self.track = tracker if tracker is not None else partial(adapters.track_leg, controllers=pool)
        self.progress = progress
        self.bodies = RobotBodies.from_robot(self.robot)   # the arm's collision shapes, for the clearance check

    # ------------------------------------------------------------------ the loop
    def run(self) -> MissionResult:
        sc, robot = self.scenario, self.robot
        tasks = sc.tasks(robot)
        x = sc.start_state(robot)
        keep = sc.initial_keepouts()
        timeline = Timeline(parts=[PartEvents(t.index, t.layer, t.target, t.pickup) for t in tasks])
        result = MissionResult(sc, tasks, [], timeline, self.out_dir)
        write_text(self.out_dir / "scenario.yaml", yaml.safe_dump(sc.to_dict(), sort_keys=False))
        bar = _progress(4 * len(tasks), self.progress)
        start = time.perf_counter()
        robot.set_payload(0.0)
        try:
            for task in tasks:
                timeline.parts[task.index].printed_at = timeline.end_time
                for kind in KINDS:
                    leg = LegResult(len(result.legs), task.index, kind)
                    result.legs.append(leg)
                    bar.set_description(f"part {task.index + 1}/{len(tasks)} {kind}")
                    x, keep = self._leg(leg, task, x, keep, result)
                    self._save_summary(result, time.perf_counter() - start)
                    bar.update(1)
                    if leg.status != "ok":
                        result.status, result.reason = "failed", f"leg {leg.name}: {leg.reason}"
                        log.warning("mission stopped: %s", result.reason)
                        return result
            result.status = "complete"
            return result
        except KeyboardInterrupt:
            result.status, result.reason = "interrupted", "interrupted by the user"
            raise
        finally:
            robot.set_payload(0.0)
            bar.close()
            result.wall_time_s = time.perf_counter() - start
            self._save_summary(result, result.wall_time_s)

    def _leg(self, leg: LegResult, task: PartTask, x: np.ndarray, keep: KeepOuts, result: MissionResult):
        """Run one leg; returns the state and keep-outs after it. Failures are recorded on ``leg``."""
        sc, robot = self.scenario, self.robot
        grasp, retract = (np.asarray(j, dtype=float) for j in (sc.arm.grasp, sc.arm.retract))
        start = time.perf_counter()
        leg.keepouts = list(keep.names)
        try:
            if leg.kind == "release":
                robot.set_payload(0.0)
            leg.payload_kg = robot.payload
            trajectories = {}
            if leg.kind in PLANNED_KINDS:
                goal = task.pick_state if leg.kind == "to_printer" else task.place_state
                joints = retract if leg.kind == "to_printer" else grasp
                scene = self._leg_scene(leg, x, goal, keep, held=self._held_obstacles(leg, x, goal, keep))
                planned = self.plan(robot, scene, sc.planner, seed=self.seed * 1000 + leg.index)
                trajectories.update(planned=planned.planned, smoothed=planned.smoothed, retimed=planned.retimed)
                leg.planning = dict(planned.stats)
                if planned.waypoints is not None:
                    result.waypoints[leg.name] = (planned.waypoint_times, planned.waypoints)
                reference = planned.retimed
            else:
                joints = None
                if leg.kind == "grasp":
                    goal = task.pick_state.copy()
                    begin = task.pick_state.copy()
                    begin[robot.layout.joints] = retract
                else:
                    begin, goal = task.place_state, task.retreat_state
                reference = adapters.manipulation_reference(robot, begin, goal, sc.arm.move_time, sc.controller.dt)
                trajectories["retimed"] = reference
            tracked = self.track(robot, reference, x, keep, sc.controller, joint_targets=joints)
            flown = tracked.flown
            flown.meta.update(leg=leg.name, part=task.index, payload_kg=leg.payload_kg)
            trajectories["flown"] = flown
            leg.tracking = dict(tracked.stats)
            leg.duration = flown.duration
            leg.t0 = result.timeline.add_leg(flown, leg.index, leg.kind, task.index)
            report = flown_clearance(flown, keep, sc.checks.clearance_step, robot.layout.position, robot=robot,
                                     bodies=self.bodies, carried=sc.part.semi_axes if leg.kind == "to_place" else None)
            leg.clearance = report.as_dict()
            x_end = flown.x[-1].copy()
            ee = robot.end_effector_position(x_end)
            events = result.timeline.parts[task.index]
            problems = [] if report.ok else [
                f"flown path: the {report.closest_body} touches keep-out {report.closest!r} "
                f"(clearance {report.minimum:.3f} m)"]
            if leg.kind == "grasp":
                leg.grasp_error_m = float(np.linalg.norm(ee - task.pickup))
                robot.set_payload(sc.part.mass)
                events.grasped_at = leg.t0 + leg.duration
                if leg.grasp_error_m > sc.checks.placement_tolerance:
                    problems.append(f"end-effector {leg.grasp_error_m:.3f} m from the waiting part "
                                    f"(tolerance {sc.checks.placement_tolerance} m)")
            elif leg.kind == "to_place":
                leg.placement_error_m = float(np.linalg.norm(ee - task.target))
                events.placed_at = ee
                if leg.placement_error_m > sc.checks.placement_tolerance:
                    problems.append(f"part released {leg.placement_error_m:.3f} m from its target "
                                    f"(tolerance {sc.checks.placement_tolerance} m)")
            elif leg.kind == "release":
                events.released_at = leg.t0
                keep = keep.with_part(events.placed_at, sc.part.matrix(), name=f"part_{task.index}")
            leg.files = self._save_leg(leg, trajectories, tracked)
            result.trajectories[leg.name] = trajectories
            leg.status, leg.reason = ("failed", "; ".join(problems)) if problems else ("ok", "")
            x = x_end
        except OmplLqrError as exc:
            leg.status, leg.reason = "failed", f"{type(exc).__name__}: {exc}"
        finally:
            leg.wall_time_s = time.perf_counter() - start
            write_json(self.out_dir / "legs" / leg.name / "result.json", leg.as_dict())
        return x, keep

    def _held_obstacles(self, leg: LegResult, x: np.ndarray, goal: np.ndarray, keep: KeepOuts) -> list[dict]:
        """Configuration-space keep-outs for the part carried on a ``to_place`` leg (margins.py), at the
        part's offsets from the base at the leg's start and goal."""
        if leg.kind != "to_place" or not len(keep.physical):
            return []
        sc, robot, pos = self.scenario, self.robot, self.robot.layout.position
        offsets = distinct_offsets([robot.end_effector_position(s) - s[pos] for s in (x, goal)])
        return held_part_obstacles(keep.physical, offsets, safety_factor=sc.safety_factor,
                                   carried_radius=max(sc.part.semi_axes), margin=sc.planning_margin,
                                   plan_radius=sc.robot_radius + sc.planning_margin)

    def _leg_scene(self, leg: LegResult, x: np.ndarray, goal: np.ndarray, keep: KeepOuts,
                   held: list[dict] = ()) -> Scene:
        """The leg as a planning scene (written to ``legs/<leg>/scene.yaml`` to re-plan it alone): the
        active keep-outs, the carried part's ``held`` ones, the ball grown by ``planning_margin``."""
        sc, lay = self.scenario, self.robot.layout
        doc = {
            "name": f"{sc.name}_{leg.name}",
            "description": f"leg {leg.index} of mission {sc.name}: {leg.kind} for part {leg.part}",
            "robot": sc.robot,
            "bounds": sc.bounds.model_dump(mode="json"),
            "start": _pose(x, lay),
            "goal": _pose(goal, lay),
            "obstacles": {
                "ellipsoids": [{"name": name, "center": c.tolist(), "P": P.tolist()}
                               for name, c, P in zip(keep.physical.names, keep.physical.centers, keep.physical.P)]
                              + list(held),
                "meshes": [{"name": "printer", "box": [sc.printer.size] * 3, "center": list(sc.printer.center),
                            "rpy": list(sc.printer.rpy)}],
            },
            "robot_radius": sc.robot_radius + sc.planning_margin,
            "safety_factor": sc.safety_factor,
            "k_sigma": sc.k_sigma,
            "planner": sc.planner.model_dump(mode="json"),
            "controller": sc.controller.model_dump(mode="json"),
        }
        write_text(self.out_dir / "legs" / leg.name / "scene.yaml", yaml.safe_dump(doc, sort_keys=False))
        return Scene.from_dict(doc, source=f"leg {leg.name}")

    # ------------------------------------------------------------------ files
    def _save_leg(self, leg: LegResult, trajectories: dict, tracked) -> dict:
        folder = self.out_dir / "legs" / leg.name
        files = {}
        for kind, traj in trajectories.items():
            traj.meta.setdefault("kind", kind)
            traj.meta.update(mission_t0=leg.t0, leg=leg.name)
            files[kind] = str(traj.save(folder / f"{kind}.npz").relative_to(self.out_dir))
        if getattr(tracked, "log", None) is not None and hasattr(tracked.log, "save"):
            saved = tracked.log.save(folder, stem="flown")
            files["flown_log"] = str(saved["log"].relative_to(self.out_dir))
            files["flown"] = str(saved["trajectory"].relative_to(self.out_dir))
        files["scene"] = str((folder / "scene.yaml").relative_to(self.out_dir)) if leg.kind in PLANNED_KINDS else None
        files["result"] = str((folder / "result.json").relative_to(self.out_dir))
        return {k: v for k, v in files.items() if v}

    def _save_summary(self, result: MissionResult, wall: float) -> None:
        from .report import trajectory_index, write_summary

        result.wall_time_s = wall
        write_json(self.out_dir / "summary.json", result.as_dict())
        write_json(self.out_dir / "index.json", trajectory_index(result))
        write_summary(result, self.out_dir)


def _pose(x: np.ndarray, lay) -> dict:
    return {"position": x[lay.position].tolist(), "attitude": x[lay.attitude].tolist(),
            "velocity": x[lay.linear_velocity].tolist(), "attitude_rate": x[lay.attitude_rate].tolist(),
            "joints": x[lay.joints].tolist()}


def _progress(total: int, enabled: bool):
    from tqdm.auto import tqdm

    return tqdm(total=total, unit="leg", disable=not enabled, dynamic_ncols=True)
