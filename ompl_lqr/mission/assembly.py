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

The summary's status is true after any stop (:mod:`.runstate`): "running" with the process id and a
heartbeat while it runs (a reader sees "stopped" once that process is gone: SIGKILL, power loss),
then "complete" (every leg flown, and with ``report=True`` the report written), "failed" (a leg
failed, or an output could not be written: a full disk) or "interrupted" (Ctrl-C, SIGTERM). A rerun
into the same folder starts clean, or with ``resume=True`` continues after the last finished leg
with the robot state, payload and keep-outs restored (:mod:`.resume`).
"""
from __future__ import annotations

import contextlib
import logging
import signal
import threading
import time
from functools import partial
from pathlib import Path
from typing import Callable

import numpy as np
import yaml

from ..atomic import write_json, write_text
from ..control.faults import FaultPlan, perturbed_robot
from .. import errors
from ..errors import OmplLqrError
from ..model import RobotModel
from ..scene import KeepOuts, Scene
from . import legs as adapters
from . import resume as restoring
from . import runstate
from .events import EventSchedule, motion_doc, shifted
from .replanning import LegFlight
from .acceptance import RobotBodies, flown_clearance
from .charts import LegCharts
from .margins import distinct_offsets, held_part_obstacles
from .results import LegResult, MissionResult
from .scenario import PartTask, Scenario
from .timeline import PartEvents, Timeline

log = logging.getLogger(__name__)
KINDS = ("to_printer", "grasp", "to_place", "release")
# a write that fails (full disk, read-only folder): the OSError, or the typed error atomic.py may make of it
WRITE_ERRORS = (OSError, getattr(errors, "OutputError", OSError))
PLANNED_KINDS = ("to_printer", "to_place")


class Terminated(KeyboardInterrupt):
    """SIGTERM during a mission: stopped like Ctrl-C (status "interrupted")."""


class AssemblyMission:
    """Runs a :class:`Scenario` leg by leg. ``planner`` and ``tracker`` default to the adapters of
    :mod:`ompl_lqr.mission.legs` (tests inject stand-ins with the same signatures; the tracker is
    also given ``plant=`` and ``faults=``). The scenario's ``faults:`` section
    (:mod:`.fault_specs`) is injected into every flight: ``self.plant`` is the simulated robot (a
    perturbed copy under a model mismatch), ``self.robot`` the model planners and controllers use."""

    def __init__(self, scenario: Scenario, out_dir: str | Path, *, robot: RobotModel | None = None,
                 seed: int = 1, planner: Callable = adapters.plan_leg, tracker: Callable | None = None,
                 progress: bool = True):
        self.scenario = scenario
        self.out_dir = Path(out_dir)
        self.robot = robot if robot is not None else RobotModel.load(scenario.robot, attitude=scenario.attitude_form)
        if self.robot.attitude_form != scenario.attitude_form:
            raise errors.InputError("robot", f"{self.robot.name} ({self.robot.attitude_form})",
                                    f"the scenario is attitude_form: {scenario.attitude_form}: load the robot "
                                    f"with RobotModel.load(name, attitude={scenario.attitude_form!r})")
        self.seed = int(seed)
        self.plan = planner
        # one controller per payload, keep-outs swapped per leg (slots for every part + the printer)
        appearing = sum(ev.kind == "appear" for ev in scenario.events)
        pool = adapters.ControllerPool(max_keepouts=len(scenario.targets()) + 1 + appearing)
        self.track = tracker if tracker is not None else partial(adapters.track_leg, controllers=pool)
        self.progress = progress
        self.bodies = RobotBodies.from_robot(self.robot)   # the arm's collision shapes, for the clearance check
        self.faults: FaultPlan = scenario.faults.plan() if scenario.faults is not None else FaultPlan()
        mismatch = self.faults.mismatch
        self.robot.set_payload(0.0)
        self.plant = perturbed_robot(self.robot, mismatch.mass, mismatch.inertia) if mismatch.active else self.robot
        self.events = EventSchedule(scenario.events, scenario.controller.dt)   # keep-outs appearing / drifting
        self.charts = LegCharts(self.robot, self.plant)      # so3: each leg's attitude chart (charts.py)

    # ------------------------------------------------------------------ the loop
    def run(self, *, resume: bool = False, report: bool = False) -> MissionResult:
        """Fly every leg (see the module doc). ``resume``: continue the run found in the output
        folder; ``report``: also write the figures, replay and report.md (status "complete" only
        once they are written)."""
        sc, robot = self.scenario, self.robot
        self.charts = LegCharts(robot, self.plant)    # (so3: tasks and the start in the mission chart)
        tasks = sc.tasks(robot)            # (a scenario error comes before the folder is touched)
        x, keep = sc.start_state(robot), sc.initial_keepouts()
        previous = runstate.prepare(self.out_dir, resume)
        timeline = Timeline(parts=[PartEvents(t.index, t.layer, t.target, t.pickup) for t in tasks])
        result = MissionResult(sc, tasks, [], timeline, self.out_dir, seed=self.seed)
        self.set_payload(0.0)
        self.events = EventSchedule(sc.events, sc.controller.dt, log=result.events)
        if previous is not None:           # a resume that cannot work is an InputError, before anything is written
            try:
                x, keep = restoring.restore(self, result, previous)
            except BaseException:
                self.set_payload(0.0)
                raise
        result.run = runstate.start_run()
        bar = _progress(4 * len(tasks), self.progress)
        bar.update(len(result.legs))
        start = time.perf_counter()
        try:
            with _sigterm_as_interrupt():
                write_text(self.out_dir / "scenario.yaml", yaml.safe_dump(sc.to_dict(), sort_keys=False))
                self._save_summary(result, 0.0)
                for index in range(len(result.legs), len(KINDS) * len(tasks)):
                    task, kind = tasks[index // len(KINDS)], KINDS[index % len(KINDS)]
                    self.begin_leg(result, task, kind)
                    leg = LegResult(index, task.index, kind)
                    result.legs.append(leg)
                    bar.set_description(f"part {task.index + 1}/{len(tasks)} {kind}")
                    x, keep = self._leg(leg, task, x, keep, result)
                    self._save_summary(result, time.perf_counter() - start)
                    bar.update(1)
                    if leg.status != "ok":
                        result.status, result.reason = "failed", f"leg {leg.name}: {leg.reason}"
                        log.warning("mission stopped: %s", result.reason)
                        break
                else:
                    result.status = "complete"
                if report:
                    self._write_report(result)
            return result
        except KeyboardInterrupt as exc:
            result.status = "interrupted"
            result.reason = "terminated (SIGTERM)" if isinstance(exc, Terminated) else "interrupted by the user"
            raise
        except WRITE_ERRORS as exc:        # a full disk, a folder made read-only: the run is not complete
            result.status, result.reason = "failed", f"writing the outputs failed: {exc}"
            log.error("mission stopped: %s", result.reason)
            return result
        finally:
            self.set_payload(0.0)
            bar.close()
            result.wall_time_s = time.perf_counter() - start
            runstate.finish_run(result.run)
            try:
                self._save_summary(result, result.wall_time_s)
            except WRITE_ERRORS as exc:    # the summary keeps its last state: readers see "stopped"
                log.error("could not write the final summary: %s", exc)

    def _write_report(self, result: MissionResult) -> None:
        from .report import write_outputs

        self.charts.reset()                # (the timeline's states are in the mission chart)
        try:
            result.report = write_outputs(result, self.robot, self.out_dir)["report"]
        except WRITE_ERRORS as exc:
            if result.status == "complete":
                result.status = "failed"
            result.reason = "; ".join(r for r in (result.reason, f"the report could not be written: {exc}") if r)
            log.error("%s", result.reason)

    def set_payload(self, mass: float) -> None:
        """The part's mass on the plant, and on the controllers' model unless the fault plan hides it."""
        self.plant.set_payload(mass)
        if self.plant is not self.robot:
            self.robot.set_payload(mass if self.faults.mismatch.payload_known else 0.0)

    def begin_leg(self, result: MissionResult, task: PartTask, kind: str) -> None:
        """Bookkeeping before a leg flies: a part appears at the printer when its first leg starts."""
        if kind == KINDS[0]:
            result.timeline.parts[task.index].printed_at = result.timeline.end_time

    def _leg(self, leg: LegResult, task: PartTask, x: np.ndarray, keep: KeepOuts, result: MissionResult):
        """Run one leg; returns the state and keep-outs after it. Failures are recorded on ``leg``."""
        sc, robot = self.scenario, self.robot
        grasp, retract = (np.asarray(j, dtype=float) for j in (sc.arm.grasp, sc.arm.retract))
        start = time.perf_counter()
        t0 = result.timeline.end_time
        self.events.start_leg(leg.index, t0)
        keep = self.events.up_to(keep, t0)
        local = shifted(keep, -t0)              # the leg flies on its own clock (0 at its start)
        leg.keepouts = list(keep.names)
        try:
            if leg.kind == "release":
                self.set_payload(0.0)
            leg.payload_kg = self.plant.payload
            trajectories = {}
            goal = {"to_printer": task.pick_state, "grasp": task.pick_state, "to_place": task.place_state,
                    "release": task.retreat_state}[leg.kind]
            x, goal = self.charts.enter(x, goal)          # so3: the leg's chart (charts.py)
            if leg.kind in PLANNED_KINDS:
                joints = retract if leg.kind == "to_printer" else grasp
                scene = self._leg_scene(leg, x, goal, local, held=self._held_obstacles(leg, x, goal, local))
                planned = self.plan(robot, scene, sc.planner, seed=self.seed * 1000 + leg.index, **self.charts.start(x))
                trajectories.update(planned=planned.planned, smoothed=planned.smoothed, retimed=planned.retimed)
                leg.planning = dict(planned.stats)
                if scene.bounds != sc.bounds:       # the robot was faster than the nominal limits
                    leg.planning["bounds_raised"] = {"velocity": list(scene.bounds.velocity),
                                                     "attitude_rate": list(scene.bounds.attitude_rate)}
                if planned.waypoints is not None:
                    result.waypoints[leg.name] = (planned.waypoint_times, planned.waypoints)
                reference = planned.retimed
            else:
                joints = None
                if leg.kind == "grasp":
                    begin = goal.copy()
                    begin[robot.layout.joints] = retract
                else:
                    begin = self.charts.in_leg(task.place_state)
                reference = adapters.manipulation_reference(robot, begin, goal, sc.arm.move_time, sc.controller.dt)
                trajectories["retimed"] = reference
            faults = self.faults.at(t0, leg.index)
            if self.events.pending:           # events may come during this leg (replanning.py)
                flying = LegFlight(self, leg, t0=t0, goal=goal, joints=joints, faults=faults,
                                   planned=leg.kind in PLANNED_KINDS,
                                   held=lambda s, k: self._held_obstacles(leg, s, goal, k))
                leg.replans = flying.replans              # (filled as it flies: kept if a replan fails)
                flight = flying.fly(reference, x, keep)
                tracked, pieces, keep = flight.tracked, flight.pieces, flight.keep
                if flight.reference is not None:
                    trajectories.update(retimed_initial=reference, retimed=flight.reference)
                    trajectories.update({f"replanned_{k}": r for k, r in enumerate(flight.new_references)})
            else:
                tracked = self.track(robot, reference, x, local, sc.controller, joint_targets=joints,
                                     plant=self.plant, faults=faults)
                pieces = [(tracked.flown, local)]
            flown = tracked.flown
            flown.meta.update(leg=leg.name, part=task.index, payload_kg=leg.payload_kg)
            trajectories["flown"] = flown
            leg.tracking = dict(tracked.stats)
            carried = sc.part.semi_axes if leg.kind == "to_place" else None
            report = min((flown_clearance(piece, k, sc.checks.clearance_step, robot.layout.position, robot=robot,
                                          bodies=self.bodies, carried=carried) for piece, k in pieces),
                         key=lambda r: r.minimum)      # each piece against the keep-outs of its time
            leg.clearance = report.as_dict()
            problems = [] if report.ok else [
                f"flown path: the {report.closest_body} touches keep-out {report.closest!r} "
                f"(clearance {report.minimum:.3f} m)"]
            keep, more = self.book_leg(leg, task, flown, keep, result)
            problems += more
            for name, store in (("compute_time", result.compute_times), ("cpu_time", result.cpu_times)):
                if getattr(getattr(tracked, "log", None), name, None) is not None:
                    store[leg.name] = getattr(tracked.log, name)
            for item in (*trajectories.values(), getattr(tracked, "log", None)):   # (the log writes flown.npz)
                self.charts.stamp(item)
            leg.files = self._save_leg(leg, trajectories, tracked, result.waypoints.get(leg.name))
            result.trajectories[leg.name] = trajectories
            leg.status, leg.reason = ("failed", "; ".join(problems)) if problems else ("ok", "")
            x = self.charts.leave(flown.x[-1].copy())
        except OmplLqrError as exc:
            leg.status, leg.reason = "failed", f"{type(exc).__name__}: {exc}"
        finally:
            leg.wall_time_s = time.perf_counter() - start
            if leg.status == "pending":     # an exception on its way out (disk full, Ctrl-C): not finished
                leg.status, leg.reason = "failed", "stopped before the leg finished"
            write_json(self.out_dir / "legs" / leg.name / "result.json", leg.as_dict())
        return x, keep

    def book_leg(self, leg: LegResult, task: PartTask, flown, keep: KeepOuts,
                 result: MissionResult) -> tuple[KeepOuts, list[str]]:
        """What a flown leg changes (also replayed by :mod:`.resume`): its place on the mission clock,
        the part's events, the payload (attached when a grasp ends), the keep-outs (a released part
        joins them) and the grasp / placement errors. Returns the keep-outs after it and the
        problems found."""
        sc, tol = self.scenario, self.scenario.checks.placement_tolerance
        leg.duration = flown.duration
        leg.t0 = result.timeline.add_leg(self.charts.in_mission(flown), leg.index, leg.kind, task.index)
        ee = self.robot.end_effector_position(flown.x[-1])
        events = result.timeline.parts[task.index]
        problems = []
        if leg.kind == "grasp":
            leg.grasp_error_m = float(np.linalg.norm(ee - task.pickup))
            self.set_payload(sc.part.mass)
            events.grasped_at = leg.t0 + leg.duration
            if leg.grasp_error_m > tol:
                problems.append(f"end-effector {leg.grasp_error_m:.3f} m from the waiting part (tolerance {tol} m)")
        elif leg.kind == "to_place":
            leg.placement_error_m = float(np.linalg.norm(ee - task.target))
            events.placed_at = ee
            if leg.placement_error_m > tol:
                problems.append(f"part released {leg.placement_error_m:.3f} m from its target (tolerance {tol} m)")
        elif leg.kind == "release":
            self.set_payload(0.0)
            events.released_at = leg.t0
            keep = keep.with_part(events.placed_at, sc.part.matrix(), name=f"part_{task.index}")
        return keep, problems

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
                   held: list[dict] = (), file: str | None = "scene.yaml") -> Scene:
        """The leg as a planning scene (written to ``legs/<leg>/<file>`` to re-plan it alone; None:
        not written): the active keep-outs (on the leg's clock), the carried part's ``held`` ones, the
        ball grown by ``planning_margin``, the bounds raised to cover a start faster than them
        (:meth:`Bounds.covering`: the plan starts where the robot is)."""
        sc, lay = self.scenario, self.robot.layout
        doc = {
            "name": f"{sc.name}_{leg.name}",
            "description": f"leg {leg.index} of mission {sc.name}: {leg.kind} for part {leg.part}",
            "robot": sc.robot,
            "bounds": sc.bounds.covering(x[lay.linear_velocity], x[lay.attitude_rate]).model_dump(mode="json"),
            "start": self.charts.scene_pose(x),
            "goal": self.charts.scene_pose(goal),
            "obstacles": {
                "ellipsoids": [_ellipsoid_doc(name, c, P, m) for name, c, P, m in
                               zip(keep.physical.names, keep.physical.centers, keep.physical.P, keep.physical.motions)]
                              + list(held),
                "meshes": [{"name": "printer", "box": [sc.printer.size] * 3, "center": list(sc.printer.center),
                            "rpy": list(sc.printer.rpy)}],
            },
            "robot_radius": sc.robot_radius + sc.planning_margin,
            "safety_factor": sc.safety_factor,
            "k_sigma": sc.k_sigma,
            "planner": sc.planner.model_dump(mode="json"),
            "controller": sc.controller.model_dump(mode="json"),
            **({"attitude_form": "so3"} if self.charts.active else {}),
        }
        if file is not None:
            write_text(self.out_dir / "legs" / leg.name / file, yaml.safe_dump(doc, sort_keys=False))
        return Scene.from_dict(doc, source=f"leg {leg.name}")

    # ------------------------------------------------------------------ files
    def _save_leg(self, leg: LegResult, trajectories: dict, tracked, waypoints=None) -> dict:
        folder = self.out_dir / "legs" / leg.name
        files = {}
        if waypoints is not None:            # the re-timing set-points (Fig. 6), for a resumed report
            files["waypoints"] = str(restoring.save_waypoints(folder / "waypoints.npz", *waypoints)
                                     .relative_to(self.out_dir))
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
        runstate.beat(result.run)
        write_json(self.out_dir / "summary.json", result.as_dict())
        write_json(self.out_dir / "index.json", trajectory_index(result))
        write_summary(result, self.out_dir)


def _ellipsoid_doc(name: str, center, P, motion) -> dict:
    doc = {"name": name, "center": center.tolist(), "P": P.tolist()}
    return {**doc, "motion": motion_doc(motion)} if motion is not None else doc


@contextlib.contextmanager
def _sigterm_as_interrupt():
    """SIGTERM raises :class:`Terminated` (so the summary says "interrupted") while a mission runs
    in the main thread; the previous handler comes back afterwards."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def handler(signum, frame):
        raise Terminated()

    previous = signal.signal(signal.SIGTERM, handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


def _progress(total: int, enabled: bool):
    from tqdm.auto import tqdm

    return tqdm(total=total, unit="leg", disable=not enabled, dynamic_ncols=True)
