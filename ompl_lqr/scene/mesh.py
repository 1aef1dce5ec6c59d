"""Mesh keep-outs (the 3D printer cube, any STL/OBJ file) checked with FCL, and the robot's collision
shapes read from the ``<collision>`` elements of its URDF.

Every mesh keep-out is a *solid*: boxes are FCL boxes, file meshes are replaced by their convex hull
(an FCL ``Convex``). A triangle-soup ``BVHModel`` would only be a surface, so a robot entirely inside
a part would be reported free; the hull is conservative (it also blocks concavities). Clearances are
FCL distances: exact outside (closed-form for primitive pairs), negative = penetration depth from
FCL's EPA (good to about 1e-4 m).

Ball queries (the planners' hot path) are vectorised before FCL is asked: a box's signed distance is
closed-form (exact, no FCL call); a hull's facet planes give a signed lower bound (the largest plane
distance: exact inside, a lower bound outside), which settles every point farther than the ball
radius or inside; FCL answers only the rest (near the hull's edges and corners).
"""
from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path
from typing import Mapping, Sequence

import fcl
import numpy as np
import trimesh

from ..validation import as_array
from ..errors import InputError, SceneError
from ._args import as_points, nonnegative
from ..model.rotations import rotation
from .ellipsoid import EllipsoidSet

Array = np.ndarray


def placement(center=(0.0, 0.0, 0.0), rpy=(0.0, 0.0, 0.0)) -> Array:
    """4x4 homogeneous transform of a translation and roll/pitch/yaw."""
    T = np.eye(4)
    T[:3, :3] = rotation(as_array(rpy, "rpy", (3,)))
    T[:3, 3] = as_array(center, "center", (3,))
    return T


def _fcl_transform(T: Array) -> fcl.Transform:
    return fcl.Transform(T[:3, :3], T[:3, 3])


@dataclass(frozen=True)
class MeshObstacle:
    """One static solid keep-out: its FCL geometry, world placement and a world-frame trimesh (for
    plots and replays)."""

    name: str
    geometry: fcl.CollisionGeometry
    transform: Array
    mesh: trimesh.Trimesh

    @classmethod
    def box(cls, size, center=(0.0, 0.0, 0.0), rpy=(0.0, 0.0, 0.0), name: str = "box") -> "MeshObstacle":
        s = as_array(size, "size", (3,))
        if np.any(s <= 0):
            raise InputError("size", size, "box edges must be positive (metres)")
        T = placement(center, rpy)
        return cls(name, fcl.Box(*s), T, trimesh.creation.box(s, transform=T))

    @classmethod
    def from_file(cls, path: str | Path, center=(0.0, 0.0, 0.0), rpy=(0.0, 0.0, 0.0), scale: float = 1.0,
                  name: str | None = None) -> "MeshObstacle":
        """An STL/OBJ/PLY file in metres (times ``scale``), placed at ``center``/``rpy``; kept as its hull."""
        path = Path(path)
        if not path.is_file():
            raise SceneError("file", str(path), "mesh file not found")
        try:
            loaded = trimesh.load(str(path), force="mesh")
        except Exception as exc:  # trimesh raises many types for unreadable files
            raise SceneError("file", str(path), f"cannot read mesh ({exc})") from None
        if not isinstance(loaded, trimesh.Trimesh) or len(loaded.faces) == 0:
            raise SceneError("file", str(path), "file holds no triangles")
        hull = loaded.convex_hull
        hull.apply_scale(float(scale))
        faces = np.hstack([np.full((len(hull.faces), 1), 3), hull.faces]).ravel()
        T = placement(center, rpy)
        geometry = fcl.Convex(np.asarray(hull.vertices, dtype=float), len(hull.faces), faces)
        return cls(name or path.stem, geometry, T, hull.copy().apply_transform(T))

    def collision_object(self) -> fcl.CollisionObject:
        return fcl.CollisionObject(self.geometry, _fcl_transform(self.transform))

    @property
    def is_box(self) -> bool:
        return isinstance(self.geometry, fcl.Box)

    def signed_distance_bound(self, points: Array) -> Array:
        """(N,) for points (N, 3): a box's exact signed distance to its surface (negative inside); a
        hull's largest facet-plane distance (exact sign, a lower bound on the distance outside)."""
        R, c = self.transform[:3, :3], self.transform[:3, 3]
        if self.is_box:
            q = np.abs((points - c) @ R) - 0.5 * np.asarray(self.geometry.side, float)
            outside = np.sqrt(np.einsum("ij,ij->i", np.maximum(q, 0.0), np.maximum(q, 0.0)))
            return outside + np.minimum(q.max(axis=1), 0.0)
        normals, offsets = _facet_planes(self.mesh)
        return (points @ normals.T - offsets).max(axis=1)

    def separating_planes(self, points: Array) -> tuple[Array, Array]:
        """(normals (N, 3), offsets (N,)) for points (N, 3) outside the solid: a plane per point with
        the solid in n'x <= offset and the point beyond it. A box: the plane through the closest
        surface point, normal to the way to the point; a hull: its facet plane the point is
        farthest beyond (the hull lies behind every facet plane)."""
        points = np.atleast_2d(np.asarray(points, float))
        if self.is_box:
            R, c = self.transform[:3, :3], self.transform[:3, 3]
            half = 0.5 * np.asarray(self.geometry.side, float)
            closest = c + np.clip((points - c) @ R, -half, half) @ R.T
            away = points - closest
            normals = away / np.maximum(np.linalg.norm(away, axis=1, keepdims=True), 1e-12)
            return normals, np.einsum("ij,ij->i", normals, closest)
        normals, offsets = _facet_planes(self.mesh)
        best = np.argmax(points @ normals.T - offsets, axis=1)
        return normals[best], offsets[best]

    def enclosing_ellipsoid(self) -> tuple[Array, Array]:
        """(center, P) of an ellipsoid containing the solid: the oriented bounding box's ellipsoid with
        semi-axes sqrt(3) x half-extents (passes through the box corners), for the MPC's Eq. (ellcon)."""
        obb = self.mesh.bounding_box_oriented.primitive
        R, c = obb.transform[:3, :3], obb.transform[:3, 3]
        a = np.sqrt(3.0) * 0.5 * np.asarray(obb.extents)
        return c, R @ np.diag(1.0 / a**2) @ R.T


@dataclass(frozen=True)
class CollisionShape:
    """One URDF ``<collision>``: the link it belongs to, its FCL geometry, its pose in the link frame."""

    link: str
    geometry: fcl.CollisionGeometry
    origin: Array


@dataclass(frozen=True)
class RobotGeometry:
    """The robot's collision shapes (boxes, cylinders, spheres, meshes as hulls) from its URDF."""

    shapes: tuple[CollisionShape, ...]

    @classmethod
    def from_urdf(cls, path: str | Path) -> "RobotGeometry":
        path = Path(path)
        try:
            root = ET.parse(path).getroot()
        except (OSError, ET.ParseError) as exc:
            raise SceneError("urdf", str(path), f"cannot read URDF ({exc})") from None
        shapes = []
        for link in root.iter("link"):
            for col in link.findall("collision"):
                geometry = _urdf_geometry(col.find("geometry"), path, link.get("name"))
                origin = col.find("origin")
                xyz = _floats(origin.get("xyz", "0 0 0")) if origin is not None else (0.0,) * 3
                rpy = _floats(origin.get("rpy", "0 0 0")) if origin is not None else (0.0,) * 3
                shapes.append(CollisionShape(link.get("name"), geometry, placement(xyz, rpy)))
        return cls(tuple(shapes))

    @property
    def links(self) -> tuple[str, ...]:
        return tuple(dict.fromkeys(s.link for s in self.shapes))

    def objects_at(self, placements: Mapping[str, Array]) -> list[fcl.CollisionObject]:
        """FCL objects at the links' 4x4 world placements (``RobotModel.body_placements(x)``)."""
        objects = []
        for s in self.shapes:
            if s.link not in placements:
                raise InputError("placements", sorted(placements), f"no placement for link {s.link!r}")
            T = as_array(placements[s.link], f"placements[{s.link!r}]", (4, 4)) @ s.origin
            objects.append(fcl.CollisionObject(s.geometry, _fcl_transform(T)))
        return objects


class MeshKeepOuts:
    """A set of static solid keep-outs queried with spheres (the planners' base-centre ball) or with
    the robot's full collision geometry. Immutable; :meth:`with_obstacle` returns a grown set."""

    def __init__(self, obstacles: Sequence[MeshObstacle] = ()):
        self.obstacles = tuple(obstacles)
        names = [o.name for o in self.obstacles]
        if len(set(names)) != len(names):
            raise InputError("meshes", names, "mesh obstacle names must be unique")
        self._objects = [o.collision_object() for o in self.obstacles]

    def __len__(self) -> int:
        return len(self.obstacles)

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(o.name for o in self.obstacles)

    def with_obstacle(self, obstacle: MeshObstacle) -> "MeshKeepOuts":
        return MeshKeepOuts(self.obstacles + (obstacle,))

    # ------------------------------------------------------------------ sphere queries
    def clearance(self, points, radius: float = 0.0) -> Array | float:
        """(N,) signed distance [m] from a ball of ``radius`` at each point to the nearest keep-out
        (+inf without keep-outs; negative = penetration depth)."""
        pts, single = as_points(points)
        ball = fcl.CollisionObject(fcl.Sphere(nonnegative(radius, "radius")), fcl.Transform())
        out = np.full(len(pts), np.inf)
        for n, p in enumerate(pts):  # FCL answers one pair per call
            ball.setTranslation(p)
            out[n] = min((_signed_distance(obj, ball) for obj in self._objects), default=np.inf)
        return float(out[0]) if single else out

    def is_free(self, points, radius: float = 0.0) -> Array | bool:
        """(N,) True where a ball of ``radius`` at the point touches no keep-out (module doc: closed
        form for boxes, FCL only where a hull's plane bound cannot decide)."""
        pts, single = as_points(points)
        radius = nonnegative(radius, "radius")
        out = np.ones(len(pts), dtype=bool)
        ball = None
        for obstacle, obj in zip(self.obstacles, self._objects):
            live = np.flatnonzero(out)
            if live.size == 0:
                break
            d = obstacle.signed_distance_bound(pts[live])
            if obstacle.is_box:
                out[live] = d > radius
                continue
            out[live[d < 0.0]] = False                     # inside the hull
            unsure = live[(d >= 0.0) & (d <= radius)]
            if unsure.size:
                ball = ball or fcl.CollisionObject(fcl.Sphere(radius), fcl.Transform())
                for n in unsure:
                    ball.setTranslation(pts[n])
                    out[n] = not _collides(obj, ball)
        return bool(out[0]) if single else out

    def blocking(self, point, radius: float = 0.0) -> list[str]:
        """Names of the keep-outs a ball at one ``point`` touches (for error messages)."""
        ball = fcl.CollisionObject(fcl.Sphere(nonnegative(radius, "radius")), _fcl_transform(placement(point)))
        return [o.name for o, obj in zip(self.obstacles, self._objects) if _collides(obj, ball)]

    # ------------------------------------------------------------------ full robot queries
    def robot_is_free(self, robot: RobotGeometry, placements: Mapping[str, Array]) -> bool:
        """True if no collision shape of the robot, placed by ``placements``, touches a keep-out."""
        parts = robot.objects_at(placements)
        return not any(_collides(obj, part) for obj in self._objects for part in parts)

    def robot_clearance(self, robot: RobotGeometry, placements: Mapping[str, Array]) -> float:
        """Smallest signed distance [m] between the placed robot and any keep-out."""
        parts = robot.objects_at(placements)
        return min((_signed_distance(obj, part) for obj in self._objects for part in parts), default=np.inf)

    def enclosing_ellipsoids(self) -> EllipsoidSet:
        """One ellipsoid around each keep-out (for controllers that only know Eq. (ellcon))."""
        if not self.obstacles:
            return EllipsoidSet.empty()
        pairs = [o.enclosing_ellipsoid() for o in self.obstacles]
        return EllipsoidSet(np.stack([c for c, _ in pairs]), np.stack([P for _, P in pairs]), self.names)


def _facet_planes(mesh: trimesh.Trimesh) -> tuple[Array, Array]:
    """Outward unit normals (F, 3) and offsets (F,) of a convex mesh's faces: n . x <= b inside."""
    cached = mesh.metadata.get("_ompl_lqr_planes")
    if cached is None:
        normals = np.asarray(mesh.face_normals, float)
        offsets = np.einsum("ij,ij->i", normals, np.asarray(mesh.triangles_center, float))
        cached = mesh.metadata["_ompl_lqr_planes"] = (normals, offsets)
    return cached


def _collides(a: fcl.CollisionObject, b: fcl.CollisionObject) -> bool:
    return fcl.collide(a, b, fcl.CollisionRequest(), fcl.CollisionResult()) > 0


def _signed_distance(a: fcl.CollisionObject, b: fcl.CollisionObject) -> float:
    # FCL's unsigned distance is exact for primitive pairs; the signed (GJK/EPA) one is only good to
    # ~1e-4 m, so ask for it only when the shapes overlap (FCL then reports a non-positive distance)
    d = float(fcl.distance(a, b, fcl.DistanceRequest(), fcl.DistanceResult()))
    if d > 0.0:
        return d
    return min(0.0, float(fcl.distance(a, b, fcl.DistanceRequest(enable_signed_distance=True), fcl.DistanceResult())))


def _floats(text: str) -> tuple[float, ...]:
    return tuple(float(v) for v in text.split())


def _urdf_geometry(geom: ET.Element | None, urdf: Path, link: str | None) -> fcl.CollisionGeometry:
    shape = geom[0] if geom is not None and len(geom) else None
    where = f"link {link!r} <collision>"
    if shape is None:
        raise SceneError("urdf", str(urdf), f"{where} has no geometry")
    if shape.tag == "box":
        return fcl.Box(*_floats(shape.get("size")))
    if shape.tag == "cylinder":  # URDF and FCL cylinders both run along the local z axis
        return fcl.Cylinder(float(shape.get("radius")), float(shape.get("length")))
    if shape.tag == "sphere":
        return fcl.Sphere(float(shape.get("radius")))
    if shape.tag == "mesh":
        filename = shape.get("filename", "")
        if "://" in filename:
            raise SceneError("urdf", filename, f"{where}: only mesh paths relative to the URDF are supported")
        scale = _floats(shape.get("scale", "1 1 1"))[0]
        return MeshObstacle.from_file(urdf.parent / filename, scale=scale).geometry
    raise SceneError("urdf", str(urdf), f"{where}: unsupported geometry <{shape.tag}>")
