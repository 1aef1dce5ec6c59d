"""A planning scene read from YAML: bounds, start and goal, keep-outs, free-form settings.

The schema (pydantic v2, unknown keys rejected) is documented with an example in ``docs/scenes.md``.
Every problem, whether a wrong shape, a non-positive-definite P, a missing mesh file, or a start
inside a keep-out, raises :class:`~ompl_lqr.errors.SceneError` whose ``field`` is the dotted path
in the file (``obstacles.ellipsoids[3].P``).
"""
from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any, Literal

import numpy as np
import yaml
from pydantic import BeforeValidator, PrivateAttr, ValidationError, field_validator, model_validator

from .. import resources
from ..validation import check_symmetric_psd
from ..errors import InputError, SceneError, in_file
from ..yamlfile import read_mapping, validation_error
from .ellipsoid import EllipsoidSet, Motion, ellipsoid_matrix
from .keepouts import KeepOuts
from .mesh import MeshKeepOuts, MeshObstacle
from .schema import FileHeader, Finite, Positive, PositiveVec3, Spec, Vec3

Mat3 = tuple[Vec3, Vec3, Vec3]
# a per-axis magnitude written as one number (all axes) or a 3-vector
Magnitudes = Annotated[PositiveVec3, BeforeValidator(lambda v: (v,) * 3 if isinstance(v, (int, float)) else v)]
HALF_PI = float(np.pi / 2)


def _as_rpy(value):
    """A pose attitude in any :class:`~.attitude_input.AttitudeSpec` form -> ZYX roll/pitch/yaw
    (the Euler planners' coordinates; a plain 3-list already is)."""
    if isinstance(value, dict):
        from ..model.rotations import euler_from_rotation
        from .attitude_input import AttitudeSpec

        return tuple(float(a) for a in euler_from_rotation(AttitudeSpec.model_validate(value).rotation()))
    return value


AttitudeRpy = Annotated[Vec3, BeforeValidator(_as_rpy)]


class Box(Spec):
    """An axis-aligned box ``low <= v <= high`` (element-wise)."""

    low: Vec3
    high: Vec3

    @model_validator(mode="after")
    def _ordered(self):
        if any(lo >= hi for lo, hi in zip(self.low, self.high)):
            raise ValueError(f"need low < high in every axis (low {self.low}, high {self.high})")
        return self

    def contains(self, v) -> bool:
        v = np.asarray(v, dtype=float)
        return bool(np.all(v >= self.low) and np.all(v <= self.high))


def _symmetric_box(limit: tuple[float, float, float]) -> Box:
    return Box(low=tuple(-v for v in limit), high=tuple(limit))


class Bounds(Spec):
    """Bounds of the planned base state. ``velocity`` and ``attitude_rate`` are per-axis magnitudes
    (scalar or 3-vector); defaults are Astrobee's nominal flight mode (0.2 m/s, 10 deg/s)."""

    position: Box
    attitude: Box = Box(low=(-np.pi, -1.4, -np.pi), high=(np.pi, 1.4, np.pi))
    velocity: Magnitudes = (0.2,) * 3
    attitude_rate: Magnitudes = (0.1745,) * 3

    def check_pitch_regular(self) -> None:
        """ZYX Euler angles are singular at pitch = +-pi/2 (ompl_lqr.model.rotations): an Euler
        scene's pitch bounds lie strictly inside."""
        box = self.attitude
        if box.low[1] <= -HALF_PI or box.high[1] >= HALF_PI:
            raise SceneError("bounds.attitude", {"low": list(box.low), "high": list(box.high)},
                             f"pitch bounds must lie strictly inside (-pi/2, pi/2) (got [{box.low[1]}, {box.high[1]}]); "
                             "attitude_form: so3 lifts this")

    def covering(self, velocity, attitude_rate, slack: float = 1.05) -> "Bounds":
        """These bounds with the velocity and rate magnitudes raised (to ``slack`` times) where a state's
        ``velocity`` / ``attitude_rate`` exceed them: a robot in flight may be faster than the
        nominal limits (after a grasp of an unknown payload, say), and a plan must start where it
        is. Bounds the state already meets come back unchanged (the same object)."""
        raised = {}
        for name, value in (("velocity", velocity), ("attitude_rate", attitude_rate)):
            limit = np.asarray(getattr(self, name), dtype=float)
            need = np.abs(np.asarray(value, dtype=float))
            if np.any(need > limit):
                raised[name] = tuple(float(v) for v in np.where(need > limit, slack * need, limit))
        return self.model_copy(update=raised) if raised else self

    @property
    def velocity_box(self) -> Box:
        return _symmetric_box(self.velocity)

    @property
    def attitude_rate_box(self) -> Box:
        return _symmetric_box(self.attitude_rate)

    def base_box(self) -> tuple[np.ndarray, np.ndarray]:
        """(low, high) over the base state [position, attitude, velocity, attitude rate] (12,)."""
        boxes = (self.position, self.attitude, self.velocity_box, self.attitude_rate_box)
        return np.concatenate([b.low for b in boxes]), np.concatenate([b.high for b in boxes])


class Pose(Spec):
    """A base state: position [m], attitude (ZYX roll/pitch/yaw [rad] as a 3-list, or a mapping
    ``{rpy | quaternion | rotation_vector: ...}``, :mod:`.attitude_input`; stored as roll/pitch/yaw),
    world velocity, Euler rates, arm joints."""

    position: Vec3
    attitude: AttitudeRpy = (0.0, 0.0, 0.0)
    velocity: Vec3 = (0.0, 0.0, 0.0)
    attitude_rate: Vec3 = (0.0, 0.0, 0.0)
    joints: tuple[Finite, ...] | None = None

    def base_state(self) -> np.ndarray:
        """[position, attitude, velocity, attitude rate] (12,), the order of :meth:`Bounds.base_box`."""
        return np.concatenate([self.position, self.attitude, self.velocity, self.attitude_rate])

    def state(self, layout) -> np.ndarray:
        """The full state in a :class:`~ompl_lqr.model.StateLayout` (joints 0 when not given)."""
        x = np.zeros(layout.nx)
        x[layout.position], x[layout.attitude] = self.position, self.attitude
        x[layout.linear_velocity], x[layout.attitude_rate] = self.velocity, self.attitude_rate
        if self.joints is not None:
            if len(self.joints) != layout.n_joints:
                raise InputError("joints", self.joints, f"expected {layout.n_joints} joint angles")
            x[layout.joints] = self.joints
        return x


class Goal(Pose):
    tolerance: Positive | None = None  # position tolerance [m]; None lets the planner choose


class MotionSpec(Spec):
    """Either waypoints ``times`` + ``offsets`` (from the obstacle's ``center``) or a ``velocity``."""

    times: list[Finite] | None = None
    offsets: list[Vec3] | None = None
    velocity: Vec3 | None = None
    extrapolate: bool = False

    @model_validator(mode="after")
    def _one_kind(self):
        waypoints = self.times is not None or self.offsets is not None
        if waypoints == (self.velocity is not None):
            raise ValueError("give either times + offsets or velocity")
        self.motion()  # raises if the waypoints are inconsistent
        return self

    def motion(self) -> Motion:
        if self.velocity is not None:
            return Motion.constant_velocity(self.velocity)
        return Motion(np.asarray(self.times or [], dtype=float), np.asarray(self.offsets or [], dtype=float).reshape(-1, 3),
                      self.extrapolate)


class EllipsoidSpec(Spec):
    """A part: ``center`` and either ``semi_axes`` (+ ``rpy``) or a full ``P``; optional position
    ``covariance`` (tracking uncertainty) and ``motion``."""

    name: str | None = None
    center: Vec3
    semi_axes: PositiveVec3 | None = None
    rpy: Vec3 = (0.0, 0.0, 0.0)
    P: Mat3 | None = None
    covariance: Mat3 | None = None
    motion: MotionSpec | None = None

    @field_validator("P")
    @classmethod
    def _definite(cls, P):
        if P is not None:
            check_symmetric_psd(np.asarray(P), "P", strict=True)
        return P

    @field_validator("covariance")
    @classmethod
    def _semidefinite(cls, cov):
        if cov is not None:
            check_symmetric_psd(np.asarray(cov), "covariance")
        return cov

    @model_validator(mode="after")
    def _one_shape(self):
        if (self.semi_axes is None) == (self.P is None):
            raise ValueError("give exactly one of semi_axes or P")
        return self

    def matrix(self) -> np.ndarray:
        return np.asarray(self.P) if self.P is not None else ellipsoid_matrix(self.semi_axes, self.rpy)


class MeshSpec(Spec):
    """A solid keep-out: a ``box`` (edge lengths) or a mesh ``file`` (relative to the scene file)."""

    name: str | None = None
    box: PositiveVec3 | None = None
    file: str | None = None
    center: Vec3 = (0.0, 0.0, 0.0)
    rpy: Vec3 = (0.0, 0.0, 0.0)
    scale: Positive = 1.0

    @model_validator(mode="after")
    def _one_kind(self):
        if (self.box is None) == (self.file is None):
            raise ValueError("give exactly one of box or file")
        return self

    def obstacle(self, base_dir: Path, name: str) -> MeshObstacle:
        if self.box is not None:
            return MeshObstacle.box(self.box, self.center, self.rpy, name)
        return MeshObstacle.from_file(base_dir / self.file, self.center, self.rpy, self.scale, name)


class Obstacles(Spec):
    ellipsoids: list[EllipsoidSpec] = []
    meshes: list[MeshSpec] = []


class Scene(FileHeader):
    """A validated scene (the :class:`~.schema.FileHeader` fields, then the ones below). Build with
    :meth:`load` (a shipped name or a YAML path), :meth:`from_yaml` or :meth:`from_dict`; these also
    check that start and goal are inside the bounds and clear of every keep-out."""

    attitude_form: Literal["euler", "so3"] = "euler"   # so3: any attitude (bounds.attitude not used)
    bounds: Bounds
    start: Pose
    goal: Goal
    obstacles: Obstacles = Obstacles()
    planner: dict[str, Any] = {}
    controller: dict[str, Any] = {}

    _base_dir: Path = PrivateAttr(default=Path("."))
    _keepouts: KeepOuts | None = PrivateAttr(default=None)

    # ------------------------------------------------------------------ loading
    @classmethod
    def from_dict(cls, doc: dict, base_dir: str | Path = ".", source: str = "<dict>") -> "Scene":
        """Validate a parsed document; mesh files are looked up relative to ``base_dir``."""
        try:
            scene = cls.model_validate(doc)
        except ValidationError as exc:
            raise validation_error(exc, source) from None
        scene._base_dir = Path(base_dir)
        if scene.attitude_form == "euler":
            scene.bounds.check_pitch_regular()
        scene._keepouts = scene._build_keepouts()
        scene._check_endpoints()
        return scene

    @classmethod
    def from_yaml(cls, path: str | Path) -> "Scene":
        path = Path(path)
        doc = read_mapping(path, "scene file", "scene", SceneError)
        try:
            return cls.from_dict(doc, path.parent, str(path))
        except InputError as exc:   # the start/goal and mesh checks: say which file
            raise in_file(exc, str(path)) from None

    @classmethod
    def load(cls, name_or_path: str | Path) -> "Scene":
        """A YAML file (a path ending in .yaml/.yml, or any existing file) or a shipped scene by name
        (``printer_to_site``, ...; see :func:`shipped_scenes`)."""
        path = Path(name_or_path)
        if path.suffix in (".yaml", ".yml") or path.is_file():
            return cls.from_yaml(path)
        shipped = resources.scene_file(str(name_or_path))
        if not shipped.is_file():
            raise SceneError("scene", str(name_or_path),
                             f"no such file and no shipped scene of that name (have {shipped_scenes()})")
        return cls.from_yaml(shipped)

    # ------------------------------------------------------------------ keep-outs
    @property
    def keepouts(self) -> KeepOuts:
        """The combined checker for the base centre (ellipsoids inflated, meshes tested with the ball)."""
        if self._keepouts is None:
            self._keepouts = self._build_keepouts()
        return self._keepouts

    def _build_keepouts(self) -> KeepOuts:
        specs = self.obstacles.ellipsoids
        names = [s.name or f"ellipsoid_{i}" for i, s in enumerate(specs)]
        mesh_names = [s.name or f"mesh_{i}" for i, s in enumerate(self.obstacles.meshes)]
        _check_unique(names + mesh_names)
        physical = EllipsoidSet(np.array([s.center for s in specs]).reshape(-1, 3),
                                np.array([s.matrix() for s in specs]).reshape(-1, 3, 3), tuple(names),
                                tuple(s.motion.motion() if s.motion else None for s in specs))
        cov = np.array([s.covariance if s.covariance is not None else np.zeros((3, 3)) for s in specs])
        meshes = []
        for i, (spec, name) in enumerate(zip(self.obstacles.meshes, mesh_names)):
            try:
                meshes.append(spec.obstacle(self._base_dir, name))
            except SceneError as exc:
                raise SceneError(f"obstacles.meshes[{i}].{exc.field}", exc.value, exc.reason) from None
        has_cov = any(s.covariance is not None for s in specs)
        return KeepOuts.build(physical, MeshKeepOuts(meshes), self.inflation(), cov.reshape(-1, 3, 3) if has_cov else None)

    def _check_endpoints(self) -> None:
        horizon = self.keepouts.ellipsoids.end_time()
        for label, pose, times in (("start", self.start, (0.0,)), ("goal", self.goal, (0.0, horizon))):
            groups = (("position", self.bounds.position), ("attitude", self.bounds.attitude),
                      ("velocity", self.bounds.velocity_box), ("attitude_rate", self.bounds.attitude_rate_box))
            for group, box in groups:
                if group == "attitude" and self.attitude_form == "so3":
                    continue      # any rotation: the so3 planner bounds its chart instead
                value = getattr(pose, group)
                if not box.contains(value):
                    raise SceneError(f"{label}.{group}", value,
                                     f"outside bounds.{group} [{list(box.low)}, {list(box.high)}]")
            for t in times:
                hit = self.keepouts.blocking(pose.position, t if self.keepouts.ellipsoids.has_motion else None)
                if hit:
                    raise SceneError(f"{label}.position", pose.position,
                                     f"inside keep-out {hit[0]!r} at t = {t:g} s (keep-outs are inflated by "
                                     f"robot_radius {self.robot_radius:g} m)")


def shipped_scenes() -> list[str]:
    """Names of the single-leg scenes in ``data/scenes`` (files with a ``goal``; mission files such as
    ``pyramid_assembly.yaml`` share the folder but follow the mission schema)."""
    names = []
    for path in sorted((resources.data_dir() / "scenes").glob("*.yaml")):
        doc = yaml.safe_load(path.read_text())
        if isinstance(doc, dict) and "goal" in doc:
            names.append(path.stem)
    return names


def _check_unique(names: list[str]) -> None:
    seen = set()
    for n in names:
        if n in seen:
            raise SceneError("obstacles", n, "obstacle names must be unique")
        seen.add(n)
