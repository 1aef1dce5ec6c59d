"""The assembly scenario: a YAML file saying what to build, where, with which robot, planner and
controller (``data/scenes/pyramid_assembly.yaml`` is the paper's 10-part pyramid).

Schema (pydantic v2, unknown keys rejected; every problem raises :class:`~ompl_lqr.errors.SceneError`
naming the dotted field, e.g. ``structure.parts[3]``, and the offending value)::

    name: pyramid_assembly
    attitude_form: euler                # euler (default, the paper's ZYX state) or so3 (any attitude)
    robot: astrobee_arm                 # shipped robot name
    bounds: {position: {low: [...], high: [...]}, velocity: 0.2, attitude_rate: 0.1745}
    start: {position: [x, y, z], attitude: [roll, pitch, yaw]}
    printer: {center: [...], size: 0.5, pickup: [...]}   # cube keep-out; pickup = where a printed part waits
    part: {semi_axes: [a, b, c], mass: 1.0}              # each part's physical ellipsoid [m] and mass [kg]
    robot_radius: 0.25                  # the base is a ball of this radius (planners' model)
    safety_factor: 1.2                  # the paper's P_obs safety factor: semi-axes times this, then + ball
    k_sigma: 3.0                        # covariance confidence scale (these fields: scene/schema.py's FileHeader)
    planning_margin: 0.05               # legs planned with the ball + this; the carried part kept this clear
    structure: {layout: pyramid, base_center: [...], spacing: 0.3, levels: 3}   # or layout: explicit,
                                        # parts: [[x,y,z], {center: [x,y,z], approach: up}, ...]
    arm: {grasp: [0.785398, 0.0], retract: [0.0, 0.0], move_time: 3.0}
    approach: {retreat: 0.2, yaw_candidates: 24}
    planner: {name: lqr_rrtstar, iterations_per_leg: 500, time_per_leg: 30.0, options: {}}
    controller: {name: nmpc, dt: 0.1, horizon: 10, options: {}, realtime: {delay: step, budgets: true}}
    checks: {placement_tolerance: 0.05, clearance_step: 0.01}
    faults: {seed: 0, solver: {kind: nan, probability: 0.1}, actuator: {at: 60, scale: 0.5},
             mismatch: {mass: 0.2, inertia: -0.2, payload_known: false}, noise: {position: 0.005},
             impulse: {impulse: [0.2, 0, 0], every: 30}}   # optional: docs/errors.md

How the robot meets a part (:meth:`Scenario.tasks`): :mod:`.approach` (level by default; a part
entry ``{center: [...], approach: up}`` puts the arm straight up, which needs ``attitude_form: so3``).
``attitude_form: so3`` (default ``euler``, the paper's) flies the mission in the robot's so3 form, any
attitude allowed (:mod:`.charts`: each leg re-centres the chart).
"""
from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any, Literal

import numpy as np
from pydantic import Field, ValidationError, model_validator

from .. import resources
from ..errors import InputError, SceneError
from ..scene import Bounds, EllipsoidSet, KeepOuts, MeshKeepOuts, MeshObstacle, Pose, ellipsoid_matrix
from ..scene import pyramid_layout
from ..scene.schema import Factor, FileHeader, Finite, NonNegative, Positive, PositiveVec3, Spec, Vec3
from ..yamlfile import read_mapping, validation_error
from .charts import check_attitude_form
from .approach import PartEntry, PartTask, check_approaches, part_tasks
from .preflight import check_scenario
from .fault_specs import FaultsSpec
from .events import EventSpec, ReplanningSettings

DEFAULT_SCENARIO = "pyramid_assembly"
LAYER_TOLERANCE = 0.02  # parts whose centres differ by less than this in z share a layer [m]


class PrinterSpec(Spec):
    """The 3D printer: a cube keep-out (edge ``size``) and the point where a printed part waits."""

    center: Vec3 = (0.0, 0.0, 0.0)
    size: Positive = 0.5
    rpy: Vec3 = (0.0, 0.0, 0.0)
    pickup: Vec3

    def obstacle(self) -> MeshObstacle:
        return MeshObstacle.box((self.size,) * 3, self.center, self.rpy, name="printer")


class PartSpec(Spec):
    """Every part's physical ellipsoid (semi-axes along the world axes) and mass."""

    semi_axes: PositiveVec3 = (0.1, 0.1, 0.1)
    mass: NonNegative = 1.0

    def matrix(self) -> np.ndarray:
        return ellipsoid_matrix(self.semi_axes)


class StructureSpec(Spec):
    """Where the parts go, in assembly order: the pyramid helper's layout, or explicit ``parts``."""

    layout: Literal["pyramid", "explicit"] = "pyramid"
    base_center: Vec3 = (0.0, 0.0, 0.0)
    spacing: Positive = 0.3
    levels: Annotated[int, Field(ge=1, le=6)] = 3
    parts: list[PartEntry] | None = None    # [x, y, z] or {center: [x, y, z], approach: level | up | down}

    @model_validator(mode="after")
    def _consistent(self):
        if self.layout == "explicit" and not self.parts:
            raise ValueError("layout 'explicit' needs a non-empty list of part centres in 'parts'")
        if self.layout == "pyramid" and self.parts is not None:
            raise ValueError("give 'parts' only with layout: explicit")
        return self

    def targets(self) -> np.ndarray:
        if self.layout == "explicit":
            return np.asarray([p.center for p in self.parts], dtype=float).reshape(-1, 3)
        return pyramid_layout(self.base_center, self.spacing, self.levels)

    def entries(self) -> list[PartEntry]:
        """Every part as a :class:`~.approach.PartEntry` (the pyramid's: level)."""
        if self.layout == "explicit":
            return list(self.parts)
        return [PartEntry(center=tuple(c)) for c in self.targets().tolist()]


class ArmSpec(Spec):
    """Arm joint targets: ``grasp`` while holding a part (the paper's pi/4), ``retract`` otherwise."""

    grasp: tuple[Finite, ...] = (float(np.pi / 4), 0.0)
    retract: tuple[Finite, ...] = (0.0, 0.0)
    move_time: Positive = 3.0   # seconds for an arm move (grasp, release)


class ApproachSpec(Spec):
    """How the base meets a part: preferably with heading ``yaw`` (arm direction Rz(yaw) (-1, 0, 0)
    for the Astrobee arm), and, within a layer, the parts farthest along the arm direction first, so
    the parts already placed never stand between the base and the next one."""

    yaw: Annotated[float, Field(ge=-np.pi, le=np.pi)] = 0.0
    order: Literal["far_first", "as_given"] = "far_first"
    retreat: Positive = 0.2                               # back-off after a release [m]
    retreat_rise: NonNegative = 0.0                       # climb per metre of back-off (1: at 45 deg)
    yaw_candidates: Annotated[int, Field(ge=1, le=360)] = 24


class RetimeSettings(Spec):
    """LQR re-timing of the smoothed path: the regulator's input weight (R = w I, Q = I) sets how
    briskly it flies; the set-point runs ``advance_tol`` ahead; ``final_tol`` ends the reference."""

    input_weight: Positive = 0.02
    advance_tol: Positive = 0.25
    final_tol: Positive = 0.005
    dt: Positive = 0.1


class PlannerSettings(Spec):
    """The planning budget per leg: ``iterations_per_leg`` planner iterations (reproducible: the same
    seed gives the same tree on any load), capped at ``time_per_leg`` seconds of wall clock; with
    ``iterations_per_leg: null`` the wall-clock ``time_per_leg`` alone is the budget (not
    reproducible under load). Both are doubled on a retry."""

    name: str = "lqr_rrtstar"
    iterations_per_leg: Annotated[int, Field(ge=1, le=10_000_000)] | None = 500
    time_per_leg: Positive = 30.0       # wall-clock cap per leg [s] (the budget when iterations_per_leg is null)
    retries: Annotated[int, Field(ge=0, le=5)] = 2   # re-plan with twice the budget when no exact solution
    smoothing: bool = True
    retime: RetimeSettings = RetimeSettings()
    options: dict[str, Any] = {}        # problem: PlanningProblem.from_scene options; params: planner parameters


class RealtimeSettings(Spec):
    """How the controller runs in time (ompl_lqr/control/realtime.py): ``delay`` "step" (each input
    lands one control step after its measurement: reproducible), "measured" (after the step's
    measured computation time), "none" (at once) or a fixed latency [s]; ``budgets``: iteration
    caps + a wall-clock guard sized to the deadline; ``guard: false`` keeps the caps without the
    guard (the same flight on any load: a sweep on a busy machine); ``deadline`` [s] (default: the
    control step)."""

    delay: Literal["step", "measured", "none"] | NonNegative = "step"
    budgets: bool = True
    guard: bool = True
    deadline: Positive | None = None


class ControllerSettings(Spec):
    name: str = "nmpc"
    dt: Positive = 0.1
    horizon: Annotated[int, Field(ge=1, le=200)] = 10
    settle_time: NonNegative = 2.0     # simulate this long past the reference's end [s]
    options: dict[str, Any] = {}
    realtime: RealtimeSettings = RealtimeSettings()


class ChecksSpec(Spec):
    placement_tolerance: Positive = 0.05  # |end-effector at release - part target| [m]
    clearance_step: Positive = 0.01       # densest spacing of clearance samples along a flown path [m]


class Scenario(FileHeader):
    """A validated assembly scenario (the :class:`~ompl_lqr.scene.schema.FileHeader` fields, then the
    ones below); build with :meth:`from_yaml`, :meth:`load` or :meth:`from_dict`."""

    attitude_form: Literal["euler", "so3"] = "euler"   # so3: any attitude (charts.py), pitched approaches
    safety_factor: Factor = 1.2           # the header's field; a scenario's parts default to the paper's 1.2
    bounds: Bounds
    start: Pose
    printer: PrinterSpec
    part: PartSpec = PartSpec()
    planning_margin: NonNegative = 0.05   # legs are planned with robot_radius + this, the carried part too (margins.py)
    structure: StructureSpec
    arm: ArmSpec = ArmSpec()
    approach: ApproachSpec = ApproachSpec()
    planner: PlannerSettings = PlannerSettings()
    controller: ControllerSettings = ControllerSettings()
    checks: ChecksSpec = ChecksSpec()
    faults: FaultsSpec | None = None      # injected faults (none by default)
    events: list[EventSpec] = []          # keep-outs appearing / drifting in flight (events.py)
    replanning: ReplanningSettings = ReplanningSettings()

    # ------------------------------------------------------------------ loading
    @classmethod
    def from_dict(cls, doc: dict, source: str = "<dict>") -> "Scenario":
        """Validate a parsed document, the legs' planner and controller settings included
        (:mod:`.preflight`), so that nothing a leg needs fails after the mission has started."""
        try:
            scenario = cls.model_validate(doc)
        except ValidationError as exc:
            raise validation_error(exc, source) from None
        if scenario.attitude_form == "euler":
            scenario.bounds.check_pitch_regular()   # the Euler form is singular at pitch = +-pi/2
        check_approaches(scenario)
        check_attitude_form(scenario)
        check_scenario(scenario, source)
        return scenario

    @classmethod
    def from_yaml(cls, path: str | Path) -> "Scenario":
        path = Path(path)
        return cls.from_dict(read_mapping(path, "scenario", "scenario", SceneError), str(path))

    @classmethod
    def load(cls, name_or_path: str | Path | None = None) -> "Scenario":
        """A file path, or a shipped scenario by name (default ``pyramid_assembly``)."""
        name_or_path = DEFAULT_SCENARIO if name_or_path is None else name_or_path
        path = Path(name_or_path)
        if path.suffix in (".yaml", ".yml") or path.exists():
            return cls.from_yaml(path)
        shipped = resources.scene_file(str(name_or_path))
        if not shipped.is_file():
            raise SceneError("scenario", str(name_or_path), "no such file and no shipped scenario of that name")
        return cls.from_yaml(shipped)

    def to_dict(self) -> dict:
        return self.model_dump(mode="json")

    # ------------------------------------------------------------------ variations
    def with_overrides(self, *, parts: int | None = None, planner: str | None = None,
                       controller: str | None = None, time_per_leg: float | None = None,
                       iterations_per_leg: int | None = None, faults: dict | None = None,
                       delay: str | float | None = None) -> "Scenario":
        """A copy with command-line overrides applied (``parts``: build only the first N). A
        ``time_per_leg`` without ``iterations_per_leg`` makes the wall clock the planning budget."""
        doc = self.to_dict()
        if parts is not None:
            n = len(self.targets())
            if int(parts) != parts or not 1 <= parts <= n:
                raise InputError("--parts", parts, f"must be an integer in 1..{n} (the structure has {n} parts)")
            entries = [self.structure.entries()[i] for i in self._order()[: int(parts)]]
            doc["structure"] = {"layout": "explicit", "parts": [e.model_dump(mode="json") for e in entries]}
        if planner is not None:
            doc["planner"]["name"] = planner
        if controller is not None:
            doc["controller"]["name"] = controller
        if time_per_leg is not None:
            doc["planner"]["time_per_leg"] = time_per_leg
            if iterations_per_leg is None:
                doc["planner"]["iterations_per_leg"] = None
        if iterations_per_leg is not None:
            doc["planner"]["iterations_per_leg"] = iterations_per_leg
        if faults is not None:
            doc["faults"] = faults
        if delay is not None:
            doc["controller"]["realtime"]["delay"] = _delay_word(delay)
        return Scenario.from_dict(doc, "command-line overrides")

    # ------------------------------------------------------------------ geometry
    def targets(self) -> np.ndarray:
        """(n, 3) part centres in assembly order: layer by layer from the bottom; within a layer as
        given or (``approach.order: far_first``) farthest along the approach direction first."""
        return self.structure.targets()[self._order()]

    def approach_pitches(self) -> np.ndarray:
        """(n,) each part's approach pitch (:mod:`.approach`), in the order of :meth:`targets`."""
        entries = self.structure.entries()
        return np.array([entries[i].pitch for i in self._order()], dtype=float)

    def _order(self) -> list[int]:
        targets = self.structure.targets()
        if self.approach.order == "as_given":
            return list(range(len(targets)))
        arm = np.array([-np.cos(self.approach.yaw), -np.sin(self.approach.yaw), 0.0])
        layers = _layer_index(targets[:, 2])
        return sorted(range(len(targets)), key=lambda i: (layers[i], -round(float(targets[i] @ arm), 6), i))

    def layers(self) -> np.ndarray:
        """(n,) layer index of each part of :meth:`targets` (0 = bottom), by height."""
        return _layer_index(self.targets()[:, 2])

    def initial_keepouts(self, margin: float = 0.0) -> KeepOuts:
        """The keep-outs before any part is placed: the printer cube (``margin``: grow the ball by it)."""
        return KeepOuts.build(EllipsoidSet.empty(), MeshKeepOuts([self.printer.obstacle()]), self.inflation(margin))

    def tasks(self, robot) -> list[PartTask]:
        """Where the base stands to grasp, place and retreat for each part (:func:`.approach.part_tasks`;
        SceneError naming the part when no pose works)."""
        return part_tasks(self, robot)

    def start_state(self, robot) -> np.ndarray:
        """The robot's state at the start (so3 robot: in its current chart)."""
        x = robot.state_from_euler(self.start.state(robot.layout), "start")
        if self.start.joints is None:
            x[robot.layout.joints] = self.arm_joints(robot)[1]
        hit = self.initial_keepouts().blocking(x[robot.layout.position])
        if hit:
            raise SceneError("start.position", self.start.position, f"inside keep-out {hit[0]!r}")
        return x

    def arm_joints(self, robot) -> tuple[np.ndarray, np.ndarray]:
        """(grasp, retract) joint targets, checked against the robot's arm."""
        n = robot.layout.n_joints
        for name in ("grasp", "retract"):
            if len(getattr(self.arm, name)) != n:
                raise SceneError(f"arm.{name}", getattr(self.arm, name), f"robot {robot.name} has {n} arm joints")
        return np.asarray(self.arm.grasp, dtype=float), np.asarray(self.arm.retract, dtype=float)


def _delay_word(delay):
    """A --delay value as the schema takes it: a model name or a latency in seconds."""
    if isinstance(delay, str) and delay.strip().lower() in ("step", "measured", "none"):
        return delay.strip().lower()
    try:
        return float(delay)
    except (TypeError, ValueError):
        raise InputError("--delay", delay, "expected step, measured, none or a latency in seconds") from None


def _layer_index(z: np.ndarray) -> np.ndarray:
    """Layer of each height (0 = lowest); heights within LAYER_TOLERANCE share a layer."""
    levels: list[float] = []
    for value in np.sort(z):
        if not levels or value - levels[-1] > LAYER_TOLERANCE:
            levels.append(float(value))
    return np.array([int(np.argmin(np.abs(np.asarray(levels) - v))) for v in z], dtype=int)
