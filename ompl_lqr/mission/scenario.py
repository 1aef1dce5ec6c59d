"""The assembly scenario: a YAML file saying what to build, where, with which robot, planner and
controller (``data/scenes/pyramid_assembly.yaml`` is the paper's 10-part pyramid).

Schema (pydantic v2, unknown keys rejected; every problem raises :class:`~ompl_lqr.errors.SceneError`
naming the dotted field, e.g. ``structure.parts[3]``, and the offending value)::

    name: pyramid_assembly
    robot: astrobee_arm                 # shipped robot name
    bounds: {position: {low: [...], high: [...]}, velocity: 0.2, attitude_rate: 0.1745}
    start: {position: [x, y, z], attitude: [roll, pitch, yaw]}
    printer: {center: [...], size: 0.5, pickup: [...]}   # cube keep-out; pickup = where a printed part waits
    part: {semi_axes: [a, b, c], mass: 1.0}              # each part's physical ellipsoid [m] and mass [kg]
    robot_radius: 0.25                  # the base is a ball of this radius (planners' model)
    safety_factor: 1.2                  # the paper's P_obs safety factor: semi-axes times this, then + ball
    k_sigma: 3.0                        # covariance confidence scale (these fields: scene/schema.py's FileHeader)
    planning_margin: 0.05               # legs planned with the ball + this; the carried part kept this clear
    structure: {layout: pyramid, base_center: [...], spacing: 0.3, levels: 3}   # or parts: [[x,y,z], ...]
    arm: {grasp: [0.785398, 0.0], retract: [0.0, 0.0], move_time: 3.0}
    approach: {retreat: 0.2, yaw_candidates: 24}
    planner: {name: lqr_rrtstar, iterations_per_leg: 500, time_per_leg: 30.0, options: {}}
    controller: {name: nmpc, dt: 0.1, horizon: 10, options: {}, realtime: {delay: step, budgets: true}}
    checks: {placement_tolerance: 0.05, clearance_step: 0.01}
    faults: {seed: 0, solver: {kind: nan, probability: 0.1}, actuator: {at: 60, scale: 0.5},
             mismatch: {mass: 0.2, inertia: -0.2, payload_known: false}, noise: {position: 0.005},
             impulse: {impulse: [0.2, 0, 0], every: 30}}   # optional: docs/errors.md

How the robot meets a part (:meth:`Scenario.tasks`): the end-effector with the arm at ``arm.grasp``
sits at a fixed offset ``o`` from the base centre (body frame). A part is grasped or placed with the
base at ``target - Rz(yaw) o``, roll = pitch = 0 (far from the Euler singularity); the yaw is the one
of ``approach.yaw_candidates`` evenly spaced angles that leaves the base farthest from every keep-out
active then (placed parts, printer), so the robot reaches in from outside the structure. After a
release the base backs off ``approach.retreat`` metres along the arm's direction before the part
becomes a keep-out (at release the base is, unavoidably, inside the part's inflated keep-out).
"""
from __future__ import annotations

from dataclasses import dataclass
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
from .preflight import check_scenario
from .fault_specs import FaultsSpec
from .events import EventSpec, ReplanningSettings

DEFAULT_SCENARIO = "pyramid_assembly"
COMFORT = 0.1          # base clearances above this [m] rank equal when choosing an approach yaw
YAW_WEIGHT = 0.1       # [m / rad]: a turn away from approach.yaw costs this much clearance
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
    parts: list[Vec3] | None = None

    @model_validator(mode="after")
    def _consistent(self):
        if self.layout == "explicit" and not self.parts:
            raise ValueError("layout 'explicit' needs a non-empty list of part centres in 'parts'")
        if self.layout == "pyramid" and self.parts is not None:
            raise ValueError("give 'parts' only with layout: explicit")
        return self

    def targets(self) -> np.ndarray:
        if self.layout == "explicit":
            return np.asarray(self.parts, dtype=float).reshape(-1, 3)
        return pyramid_layout(self.base_center, self.spacing, self.levels)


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
        scenario.bounds.check_pitch_regular()       # the mission plans and flies the Euler form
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
            doc["structure"] = {"layout": "explicit", "parts": self.targets()[: int(parts)].tolist()}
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
        targets = self.structure.targets()
        if self.approach.order == "as_given":
            return targets
        arm = np.array([-np.cos(self.approach.yaw), -np.sin(self.approach.yaw), 0.0])
        layers = _layer_index(targets[:, 2])
        order = sorted(range(len(targets)), key=lambda i: (layers[i], -round(float(targets[i] @ arm), 6), i))
        return targets[order]

    def layers(self) -> np.ndarray:
        """(n,) layer index of each part of :meth:`targets` (0 = bottom), by height."""
        return _layer_index(self.targets()[:, 2])

    def initial_keepouts(self, margin: float = 0.0) -> KeepOuts:
        """The keep-outs before any part is placed: the printer cube (``margin``: grow the ball by it)."""
        return KeepOuts.build(EllipsoidSet.empty(), MeshKeepOuts([self.printer.obstacle()]), self.inflation(margin))

    def tasks(self, robot) -> list["PartTask"]:
        """Where the base stands to grasp, place and retreat for each part (see the module doc).

        Raises SceneError naming the part when no yaw leaves the base clear of the keep-outs, when
        parts overlap, or when a pose leaves the bounds.
        """
        grasp, retract = self._joints(robot)
        offset = robot.end_effector_position(robot.hover_state(joints=grasp))
        targets, layers = self.targets(), self.layers()
        _check_parts_apart(targets, self.part.semi_axes)
        keep = self.initial_keepouts(margin=self.planning_margin)   # every pose must be valid for the planners
        pickup = np.asarray(self.printer.pickup, dtype=float)
        if not keep.meshes.is_free(pickup, max(self.part.semi_axes)):
            raise SceneError("printer.pickup", self.printer.pickup, "the waiting part would overlap the printer cube")
        yaws = np.sort(np.angle(np.exp(1j * (self.approach.yaw + np.linspace(
            0.0, 2 * np.pi, self.approach.yaw_candidates, endpoint=False)))))
        tasks = []
        for i, target in enumerate(targets):
            field = f"structure.parts[{i}]"
            pick_base, pick_yaw = self._reach(pickup, offset, yaws, keep, "printer.pickup")
            place_base, place_yaw = self._reach(target, offset, yaws, keep, field)
            away = place_base - target
            away[2] = 0.0
            away /= max(np.linalg.norm(away), 1e-12)
            away[2] = self.approach.retreat_rise
            retreat_base = place_base + self.approach.retreat * away / np.linalg.norm(away)
            after = keep.with_part(target, self.part.matrix(), name=f"part_{i}")
            line = place_base + np.linspace(0.0, 1.0, 21)[:, None] * (retreat_base - place_base)
            free = np.atleast_1d(keep.is_free(line))
            if not free.all() or not after.is_free(retreat_base):
                where = line[np.argmin(free)] if not free.all() else retreat_base
                hit = (keep.blocking(where) if not free.all() else after.blocking(where)) or ["?"]
                raise SceneError("approach.retreat", self.approach.retreat,
                                 f"backing off from part {i} to {np.round(retreat_base, 3).tolist()} does not "
                                 f"clear every keep-out ({hit[0]!r} at {np.round(where, 3).tolist()})")
            self._check_in_bounds(retreat_base, field)
            tasks.append(PartTask(
                index=i, layer=int(layers[i]), target=target.copy(), pickup=pickup.copy(),
                pick_state=robot.hover_state(pick_base, (0.0, 0.0, pick_yaw), grasp),
                place_state=robot.hover_state(place_base, (0.0, 0.0, place_yaw), grasp),
                retreat_state=robot.hover_state(retreat_base, (0.0, 0.0, place_yaw), retract)))
            keep = after
        return tasks

    def start_state(self, robot) -> np.ndarray:
        x = self.start.state(robot.layout)
        if self.start.joints is None:
            x[robot.layout.joints] = self._joints(robot)[1]
        hit = self.initial_keepouts().blocking(x[robot.layout.position])
        if hit:
            raise SceneError("start.position", self.start.position, f"inside keep-out {hit[0]!r}")
        return x

    def _joints(self, robot) -> tuple[np.ndarray, np.ndarray]:
        n = robot.layout.n_joints
        for name in ("grasp", "retract"):
            if len(getattr(self.arm, name)) != n:
                raise SceneError(f"arm.{name}", getattr(self.arm, name), f"robot {robot.name} has {n} arm joints")
        return np.asarray(self.arm.grasp, dtype=float), np.asarray(self.arm.retract, dtype=float)

    def _reach(self, point, offset, yaws, keep: KeepOuts, field: str) -> tuple[np.ndarray, float]:
        """The base position and yaw, among ``yaws``, that put the end-effector on ``point``: clear of
        every keep-out (clearances above ``COMFORT`` count the same) and turned as little as possible
        from ``approach.yaw`` (``YAW_WEIGHT``), so the robot flies without turning when it can."""
        c, s = np.cos(yaws), np.sin(yaws)
        rotated = np.stack([c * offset[0] - s * offset[1], s * offset[0] + c * offset[1],
                            np.full_like(c, offset[2])], axis=1)
        bases = np.asarray(point, dtype=float)[None] - rotated
        clearance = np.atleast_1d(keep.clearance(bases)) if len(keep.names) else np.full(len(yaws), np.inf)
        inside = np.array([self.bounds.position.contains(b) for b in bases])
        turn = np.abs(np.angle(np.exp(1j * (yaws - self.approach.yaw))))
        score = np.where(inside & (clearance > 0), np.minimum(clearance, COMFORT) - YAW_WEIGHT * turn, -np.inf)
        k = int(np.argmax(score))
        if not np.isfinite(score[k]):
            where = "inside bounds.position" if not inside.any() else "clear of the keep-outs"
            k = int(np.argmax(np.where(inside, clearance, -np.inf))) if inside.any() else k
            raise SceneError(field, np.round(point, 4).tolist(),
                             f"no approach yaw puts the base {where} (best clearance {clearance[k]:.3f} m, "
                             f"blocked by {keep.blocking(bases[k]) or 'bounds'})")
        return bases[k], float(yaws[k])

    def _check_in_bounds(self, point, field: str) -> None:
        if not self.bounds.position.contains(point):
            raise SceneError(field, np.round(point, 4).tolist(), "a base pose for this part leaves bounds.position")


@dataclass(frozen=True)
class PartTask:
    """One part's job: fetch it at ``pickup`` (base at ``pick_state``), place it at ``target`` (base at
    ``place_state``), back off to ``retreat_state``. States are full robot states at rest."""

    index: int
    layer: int
    target: np.ndarray
    pickup: np.ndarray
    pick_state: np.ndarray
    place_state: np.ndarray
    retreat_state: np.ndarray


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


def _check_parts_apart(targets: np.ndarray, semi_axes) -> None:
    """Physical parts must not overlap (conservatively: bounding spheres of the largest semi-axis)."""
    r = max(semi_axes)
    for i in range(len(targets)):
        for j in range(i):
            d = float(np.linalg.norm(targets[i] - targets[j]))
            if d < 2 * r - 1e-9:
                raise SceneError(f"structure.parts[{i}]", np.round(targets[i], 4).tolist(),
                                 f"overlaps part {j} (centres {d:.3f} m apart, parts need {2 * r:.3f} m)")
