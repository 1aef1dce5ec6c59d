"""Sweep workers: the warm state a worker keeps across runs, and how it runs one run.

A worker is built once per process (a Ray actor, or the main process with ``--serial``) from the
:class:`~.design.Design` (the spec and the base document: all it is shipped besides the runs).
For each run it first :meth:`prepare`-s, in the worker itself, what the run needs and is worth
keeping: the robot model, and the run's controllers (the NMPC's compiled PANOC problem loaded from
the disk cache and set up, ~0.2 s here, 25-80 s the first time on a machine). Then
:meth:`execute` runs the run, in a forked child by default (:mod:`.isolation`), and returns its
row of metrics. :meth:`run` does both and adds the common columns.
"""
from __future__ import annotations

import contextlib
import logging
import os
import shutil
import socket
import tempfile
import time
from functools import partial
from pathlib import Path

import numpy as np

from . import metrics as mx
from .design import Design, Run, check_document, plan_settings
from .isolation import Outcome, call, failure_line


class Worker:
    """The part every kind shares: :meth:`run` = prepare here, execute isolated, one row."""

    def __init__(self, design: Design, *, runs_dir: str | None = None, quiet: bool = True):
        self.design = design
        self.runs_dir = runs_dir
        self.quiet = quiet
        self.where = f"{socket.gethostname()}:{os.getpid()}"

    def run(self, run: Run) -> dict:
        start = time.perf_counter()
        row = {"run": run.index, "seed": run.seed, **run.values}
        try:
            self.prepare(run)
        except Exception as exc:  # a run that cannot even be set up is an error row
            outcome = Outcome("error", message=failure_line(exc))
        else:
            outcome = call(self.execute, run, isolate=self.design.spec.isolate, timeout=self.design.spec.timeout_s)
        if outcome.status == "ok":
            metrics, failure = outcome.value
            row.update(metrics, status="ok" if metrics.get("success") else "failed", message=failure)
        else:
            row.update(status=outcome.status, message=outcome.message)
        row.update(wall_time_s=time.perf_counter() - start, cpu_time_s=outcome.cpu_s, worker=self.where)
        return row

    def prepare(self, run: Run) -> None:
        """Warm what ``run`` needs (in the worker: kept for later runs)."""

    def execute(self, run: Run) -> tuple[dict, str]:
        """(metrics, one-line failure reason or '') of ``run``."""
        raise NotImplementedError

    @contextlib.contextmanager
    def _folder(self, run: Run):
        """Where the run writes its files: ``runs_dir/<run>`` (kept) or a temporary folder."""
        if self.runs_dir:
            folder = Path(self.runs_dir) / run.name
            shutil.rmtree(folder, ignore_errors=True)
            yield folder
            return
        folder = Path(tempfile.mkdtemp(prefix=f"ompl-lqr-{run.name}-"))
        try:
            yield folder
        finally:
            shutil.rmtree(folder, ignore_errors=True)

    @contextlib.contextmanager
    def _quiet(self):
        """The package's warnings (a failed leg, ...) are the row's message, not console lines; OMPL
        says only warnings and errors."""
        from ompl import util as ou

        logger = logging.getLogger("ompl_lqr")
        level, ompl_level = logger.level, ou.getLogLevel()
        if self.quiet:
            logger.setLevel(logging.ERROR)
            if ompl_level.value < ou.LOG_WARN.value:
                ou.setLogLevel(ou.LOG_WARN)
        try:
            yield
        finally:
            logger.setLevel(level)
            ou.setLogLevel(ompl_level)


# ---------------------------------------------------------------------------- missions
class MissionWorker(Worker):
    """One closed-loop assembly mission per run (:class:`~ompl_lqr.mission.assembly.AssemblyMission`)."""

    def __init__(self, design: Design, **kwargs):
        super().__init__(design, **kwargs)
        self.robots: dict = {}
        self.controllers = WarmControllers()

    def _scenario(self, run: Run):
        return check_document("mission", self.design.document(run))

    def _robot(self, scenario):
        """The scenario's robot in its attitude form (one per name and form, kept warm)."""
        from ..model import RobotModel

        key = (scenario.robot, scenario.attitude_form)
        if key not in self.robots:
            self.robots[key] = RobotModel.load(scenario.robot, attitude=scenario.attitude_form)
        return self.robots[key]

    def prepare(self, run: Run) -> None:
        scenario = self._scenario(run)
        robot = self._robot(scenario)
        pool = self.controllers.pool(robot, slots=keepout_slots(scenario), settings=scenario.controller)
        try:   # payload 0 (empty) and the part's mass: one controller when the payload is a parameter
            for payload in sorted({0.0, float(scenario.part.mass)}):
                robot.set_payload(payload)
                pool.get(robot, scenario.initial_keepouts(), scenario.controller)
        finally:
            robot.set_payload(0.0)

    def execute(self, run: Run) -> tuple[dict, str]:
        from ..mission import legs
        from ..mission.assembly import AssemblyMission
        from ..seeding import seed_run

        seed_run(run.seed)
        scenario = self._scenario(run)
        robot = self._robot(scenario)
        slots = keepout_slots(scenario)
        tracker = partial(legs.track_leg, controllers=self.controllers.view(slots))
        with self._quiet(), self._folder(run) as out:
            mission = AssemblyMission(scenario, out, robot=robot, seed=run.seed, planner=plan_leg_seeded,
                                      tracker=tracker, progress=False)
            result = mission.run()
            return mx.mission_metrics(result, out, scenario.controller.dt), result.reason


def keepout_slots(scenario) -> int:
    """Keep-out slots the mission's controllers need, as AssemblyMission sizes its own pool: every
    part, the printer and every keep-out an event makes appear."""
    return len(scenario.targets()) + 1 + sum(ev.kind == "appear" for ev in scenario.events)


def plan_leg_seeded(robot, scene, settings, *, seed: int, **kwargs):
    """The mission's leg planner, with the leg's seed given to our planner's sampler as well (the
    mission seeds only the smoother; OMPL's planners follow OMPL's RNG, seeded per run). A bridge
    until the mission seeds its planners itself (issue 10: bit-identical runs)."""
    from ..mission import legs
    from ..planning import registry

    params = dict(settings.options.get("params", {}))
    if registry.load_config(settings.name).is_ours and "seed" not in params:
        params["seed"] = int(seed)
        settings = settings.model_copy(update={"options": {**settings.options, "params": params}})
    return legs.plan_leg(robot, scene, settings, seed=seed, **kwargs)   # start_time: a replanned leg


class WarmControllers:
    """The mission's :class:`~ompl_lqr.mission.legs.ControllerPool`-s kept across runs, one per robot
    model (masses and inertias without the payload, actuator limits), keep-out slot count and
    controller settings (a pool keys its controllers by name and payload only), so a run whose
    controller model or settings (horizon, options, time budgets) differ never reuses another's."""

    def __init__(self):
        self._pools: dict = {}

    def pool(self, robot, slots: int, settings):
        from ..mission.legs import ControllerPool

        key = (model_key(robot), int(slots), settings.model_dump_json())
        if key not in self._pools:
            self._pools[key] = ControllerPool(max_keepouts=int(slots))
        return self._pools[key]

    def view(self, slots: int) -> "_SlotView":
        return _SlotView(self, slots)


class _SlotView:
    """What a mission's tracker is given as ``controllers``: the pools of one slot count."""

    def __init__(self, warm: WarmControllers, slots: int):
        self.warm, self.slots = warm, slots

    def get(self, robot, keepouts, settings):
        return self.warm.pool(robot, self.slots, settings).get(robot, keepouts, settings)


def model_key(robot) -> tuple:
    """What a controller build reads from ``robot``, payload excluded (ControllerPool keys that, and
    an so3 robot's chart centre)."""
    model = robot.pin_model
    bodies = []
    for j in range(1, model.njoints):
        inertia = robot._ee_joint_inertia if j == robot._ee_joint else model.inertias[j]
        bodies.append((float(inertia.mass), tuple(np.asarray(inertia.lever, float).round(12)),
                       tuple(np.asarray(inertia.inertia, float).ravel().round(12))))
    limits = tuple(np.asarray(robot.limits.lower, float)) + tuple(np.asarray(robot.limits.upper, float))
    return robot.name, robot.attitude_form, tuple(bodies), limits


# ---------------------------------------------------------------------------- planning problems
class PlanWorker(Worker):
    """One leg planned, smoothed and re-timed per run (the mission's leg planner on a scene)."""

    def __init__(self, design: Design, **kwargs):
        super().__init__(design, **kwargs)
        self.robots: dict = {}

    def _scene(self, run: Run):
        return check_document("plan", self.design.document(run), self.design.base_dir)

    def prepare(self, run: Run) -> None:
        from ..model import RobotModel

        scene = self._scene(run)
        if (scene.robot, scene.attitude_form) not in self.robots:
            self.robots[scene.robot, scene.attitude_form] = RobotModel.load(scene.robot, attitude=scene.attitude_form)

    def execute(self, run: Run) -> tuple[dict, str]:
        from ..errors import PlanningError
        from ..seeding import seed_run

        seed_run(run.seed)
        scene = self._scene(run)
        with self._quiet():
            try:
                planned = plan_leg_seeded(self.robots[scene.robot, scene.attitude_form], scene, plan_settings(scene),
                                          seed=run.seed)
            except PlanningError as exc:
                return {"success": False}, str(exc).splitlines()[0]
        return mx.plan_metrics(planned), ""


WORKERS = {"mission": MissionWorker, "plan": PlanWorker}


def make_worker(design: Design, **kwargs) -> Worker:
    """The worker for ``design``'s kind (what a Ray actor builds once)."""
    return WORKERS[design.kind](design, **kwargs)
