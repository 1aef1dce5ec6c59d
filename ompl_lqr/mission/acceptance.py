"""The mission's acceptance checks: dense clearance of a flown path, for the whole robot, and the
placement error.

Three bodies are checked, each against every keep-out active during the leg (the printer cube,
every part placed before it), and reported separately:

* ``base``: the planners' model, a ball of ``robot_radius`` about the base centre, against the
  inflated part ellipsoids (semi-axes times ``safety_factor``, then grown by the ball) and the cube
  (exact FCL distance of the ball). This is what the planners and the MPC guarantee.
* ``arm``: every URDF ``<collision>`` shape not on the base link (the arm links). Against the cube:
  exact FCL distances of the shapes (:meth:`MeshKeepOuts.robot_clearance`). Against the parts: a
  conservative sphere cover of each shape (:class:`SphereCover`: a cylinder cut into slabs no longer
  than its radius, each inside one sphere; a box into near-cubic cells, each inside its
  circumsphere), each sphere checked as a point against the part ellipsoids scaled by the safety
  factor and grown by the sphere's radius (:meth:`EllipsoidSet.inflated`, an outer bound, then
  :meth:`EllipsoidSet.clearance`, a lower bound): the reported clearance never exceeds the true one.
* ``part``: the carried part (``to_place`` legs), an ellipsoid at the end-effector, covered by its
  bounding sphere (radius = largest semi-axis; exact for the shipped round parts), checked the same
  way (FCL ball distance to the cube).

The flown states are re-sampled by linear interpolation of the full state so that between
consecutive samples no checked point (base centre, sphere centres, end-effector) moves more than
``step`` metres (nor more than a quarter of the smallest keep-out length, so a thin keep-out cannot
hide between two samples). The minimum signed clearance [m] per body and keep-out is reported
(a :class:`~ompl_lqr.scene.clearance.ClearanceReport`); positive means that body never touched that
keep-out. The clearance queries (point, ball and robot-mesh tests) are those of
``ompl_lqr/scene/clearance.py``; this module knows the robot: which bodies, where they are.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import fcl
import numpy as np

from ..errors import InputError
from ..scene import KeepOuts
from ..scene.clearance import (ClearanceReport, ball_profiles, is_moving, point_profiles, polyline_clearance,
                               robot_mesh_profiles, sampling_step, subdivide)
from ..scene.mesh import RobotGeometry
from ..trajectory import Trajectory


# ---------------------------------------------------------------------------- robot model for the checks
@dataclass(frozen=True)
class SphereCover:
    """Spheres fixed to robot links that together contain the links' collision shapes."""

    links: tuple[str, ...]      # (K,) the link each sphere rides on
    centers: np.ndarray         # (K, 3) in the link frame
    radii: np.ndarray           # (K,)

    @classmethod
    def from_geometry(cls, geometry: RobotGeometry) -> "SphereCover":
        links, centers, radii = [], [], []
        for shape in geometry.shapes:
            local, r = _cover(shape.geometry, shape.link)
            world = local @ shape.origin[:3, :3].T + shape.origin[:3, 3]
            links += [shape.link] * len(world)
            centers.append(world)
            radii.append(r)
        if not links:
            return cls((), np.zeros((0, 3)), np.zeros(0))
        return cls(tuple(links), np.vstack(centers), np.concatenate(radii))

    def __len__(self) -> int:
        return len(self.links)

    def world_centers(self, placements: dict) -> np.ndarray:
        """(K, 3) sphere centres for the links' 4x4 world placements."""
        out = np.empty((len(self), 3))
        for k, (link, c) in enumerate(zip(self.links, self.centers)):
            T = placements[link]
            out[k] = T[:3, :3] @ c + T[:3, 3]
        return out


def _cover(geometry, link: str) -> tuple[np.ndarray, np.ndarray]:
    """Sphere centres (in the shape frame) and radii that contain one FCL primitive."""
    if isinstance(geometry, fcl.Sphere):
        return np.zeros((1, 3)), np.array([float(geometry.radius)])
    if isinstance(geometry, fcl.Cylinder):     # along the local z axis
        r, length = float(geometry.radius), float(geometry.lz)
        n = max(1, int(np.ceil(length / r)))
        h = length / n
        z = -0.5 * length + h * (np.arange(n) + 0.5)
        return np.column_stack([np.zeros(n), np.zeros(n), z]), np.full(n, np.hypot(r, 0.5 * h))
    if isinstance(geometry, fcl.Box):
        side = np.asarray(geometry.side, dtype=float)
        n = np.maximum(1, np.ceil(side / side.min()).astype(int))
        cell = side / n
        axes = [-0.5 * s + c * (np.arange(k) + 0.5) for s, c, k in zip(side, cell, n)]
        grid = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
        return grid, np.full(len(grid), 0.5 * float(np.linalg.norm(cell)))
    raise InputError("collision geometry", f"{type(geometry).__name__} on link {link!r}",
                     "the clearance check covers spheres, cylinders and boxes only")


@dataclass(frozen=True)
class RobotBodies:
    """What the clearance check knows of the robot: the arm's collision shapes (for FCL against
    meshes) and their sphere cover (against ellipsoids). ``base_link`` is checked as the ball."""

    base_link: str
    arm: RobotGeometry
    cover: SphereCover

    @classmethod
    def from_robot(cls, robot, base_link: str | None = None) -> "RobotBodies":
        """From the robot's URDF ``<collision>`` elements; no URDF -> no arm shapes (base only)."""
        urdf = getattr(robot, "urdf", None)
        geometry = RobotGeometry.from_urdf(urdf) if urdf is not None else RobotGeometry(())
        base = base_link or (geometry.links[0] if geometry.links else "base_link")
        arm = RobotGeometry(tuple(s for s in geometry.shapes if s.link != base))
        return cls(base, arm, SphereCover.from_geometry(arm))

    @classmethod
    def base_only(cls) -> "RobotBodies":
        return cls("base_link", RobotGeometry(()), SphereCover((), np.zeros((0, 3)), np.zeros(0)))


# ---------------------------------------------------------------------------- sampling
@dataclass
class _Points:
    """World positions of the checked points at each dense state."""

    base: np.ndarray                    # (N, 3)
    spheres: np.ndarray                 # (N, K, 3)
    ee: np.ndarray                      # (N, 3)
    placements: list = field(default_factory=list)   # (N,) link placements (for FCL)


def _points(robot, states: np.ndarray, bodies: RobotBodies, position) -> _Points:
    base = states[:, position]
    n, k = len(states), len(bodies.cover)
    spheres, ee, placements = np.empty((n, k, 3)), np.empty((n, 3)), []
    for i, x in enumerate(states):
        pl = robot.body_placements(x)
        placements.append(pl)
        spheres[i] = bodies.cover.world_centers(pl)
        ee[i] = robot.end_effector_position(x)
    return _Points(base, spheres, ee, placements)


def dense_states(robot, states: np.ndarray, bodies: RobotBodies, step: float, position=slice(0, 3),
                 times=None) -> tuple[_Points, np.ndarray | None]:
    """The checked points at ``states`` re-sampled so that no checked point moves more than ``step``
    between neighbours (states, and ``times`` if given, interpolated linearly; module doc)."""
    states = np.atleast_2d(np.asarray(states, dtype=float))
    coarse = _points(robot, states, bodies, position)
    if len(states) < 2:
        return coarse, times
    tracked = np.concatenate([coarse.base[:, None], coarse.spheres, coarse.ee[:, None]], axis=1)
    moved = np.linalg.norm(np.diff(tracked, axis=0), axis=2).max(axis=1)
    pieces = np.maximum(1, np.ceil(moved / step).astype(int))
    if (pieces == 1).all():
        return coarse, times
    if times is None:
        return _points(robot, subdivide(states, pieces), bodies, position), None
    dense, dense_t = subdivide(states, pieces, times)
    return _points(robot, dense, bodies, position), dense_t


# ---------------------------------------------------------------------------- the check
def flown_clearance(flown: Trajectory, keepouts: KeepOuts, step: float = 0.01, position=slice(0, 3), *,
                    robot=None, bodies: RobotBodies | None = None, carried=None) -> ClearanceReport:
    """Minimum clearance per body and keep-out along ``flown`` (module doc). Without ``robot`` only
    the base ball is checked; ``carried``: the held part's semi-axes (None when nothing is held)."""
    step = sampling_step(keepouts, at_most=step)
    times = flown.t if is_moving(keepouts) else None
    if robot is None:
        return polyline_clearance(flown.x[:, position], keepouts, times, resolution=step)
    bodies = bodies if bodies is not None else RobotBodies.from_robot(robot)
    pts, t = dense_states(robot, flown.x, bodies, step, position, times)
    profiles = {"base": point_profiles(keepouts, pts.base, t)}
    if len(bodies.cover):
        arm = ball_profiles(keepouts, pts.spheres, bodies.cover.radii, t, meshes=False)
        profiles["arm"] = {**arm, **robot_mesh_profiles(keepouts, bodies.arm, pts.placements)}
    if carried is not None:
        profiles["part"] = ball_profiles(keepouts, pts.ee[:, None], np.array([float(np.max(carried))]), t)
    return ClearanceReport.from_profiles(profiles, len(pts.base), step)
