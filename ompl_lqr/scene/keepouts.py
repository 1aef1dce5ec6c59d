"""All keep-outs of a scene behind one point query: where may the robot's base centre be?

The robot is a ball of ``robot_radius`` around its base centre (the planners' model, 0.25 m in the
Astrobee flight software). Ellipsoids are grown once into ellipsoids that contain "part + ball"
(:meth:`Inflation.apply`), so a point test against them is a ball test; meshes are tested with the
ball directly by FCL, which is exact.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import InputError
from ._args import nonnegative, positive
from .ellipsoid import EllipsoidSet, Motion
from .mesh import MeshKeepOuts


@dataclass(frozen=True)
class Inflation:
    """How a part's physical ellipsoid becomes a keep-out for the base centre: semi-axes times
    ``safety_factor``, then grown by the ``k_sigma`` ellipsoid of the part's position covariance (if
    known), then by the ball of ``robot_radius`` (each step an outer bound, see ``ellipsoid``)."""

    robot_radius: float = 0.25
    safety_factor: float = 1.0
    k_sigma: float = 3.0

    def __post_init__(self):
        nonnegative(self.robot_radius, "robot_radius")
        if positive(self.safety_factor, "safety_factor") < 1.0:
            raise InputError("safety_factor", self.safety_factor, "must be >= 1 (it enlarges the keep-outs)")
        positive(self.k_sigma, "k_sigma")

    def apply(self, physical: EllipsoidSet, covariance=None) -> EllipsoidSet:
        grown = physical.scaled(self.safety_factor)
        return grown.inflated(self.robot_radius, covariance=covariance, k_sigma=self.k_sigma)


@dataclass(frozen=True)
class KeepOuts:
    """The combined checker. ``ellipsoids`` are the inflated keep-outs (what planners and the MPC's
    Eq. (ellconful2l) use); ``physical`` are the parts' own ellipsoids (for plots)."""

    physical: EllipsoidSet
    ellipsoids: EllipsoidSet
    meshes: MeshKeepOuts
    inflation: Inflation

    @classmethod
    def build(cls, physical: EllipsoidSet, meshes: MeshKeepOuts | None = None,
              inflation: Inflation | None = None, covariance=None) -> "KeepOuts":
        inflation = inflation or Inflation()
        return cls(physical, inflation.apply(physical, covariance), meshes or MeshKeepOuts(), inflation)

    @property
    def names(self) -> tuple[str, ...]:
        return self.ellipsoids.names + self.meshes.names

    def is_free(self, points, t=None) -> np.ndarray | bool:
        """(N,) True where the robot ball at the point is clear of every keep-out at time ``t``."""
        free = self.ellipsoids.is_free(points, t)
        return free & self.meshes.is_free(points, self.inflation.robot_radius) if len(self.meshes) else free

    def clearance(self, points, t=None) -> np.ndarray | float:
        """(N,) signed clearance [m] of the robot ball: the smaller of the ellipsoids' lower bound
        (:meth:`EllipsoidSet.clearance`) and the meshes' exact FCL distance."""
        c = self.ellipsoids.clearance(points, t)
        return np.minimum(c, self.meshes.clearance(points, self.inflation.robot_radius)) if len(self.meshes) else c

    def blocking(self, point, t: float | None = None) -> list[str]:
        """Names of the keep-outs the robot ball at one ``point`` is inside of."""
        return self.ellipsoids.blocking(point, t) + self.meshes.blocking(point, self.inflation.robot_radius)

    def smallest_length(self) -> float:
        """The paper's smallest characteristic length (end of 'Collision Avoidance'): motion checks
        must step finer. Inflated ellipsoids give their smallest semi-axis; a mesh, half its thinnest
        oriented-box extent grown by the robot ball on both sides."""
        mesh_half = [0.5 * min(o.mesh.bounding_box_oriented.primitive.extents) + self.inflation.robot_radius
                     for o in self.meshes.obstacles]
        return min([self.ellipsoids.smallest_semi_axis(), *mesh_half])

    def with_part(self, center, P, name: str | None = None, covariance=None,
                  motion: Motion | None = None) -> "KeepOuts":
        """These keep-outs plus a part placed at ``center`` with physical shape ``P``, inflated by the
        same rule (during assembly each placed part becomes an obstacle)."""
        part = EllipsoidSet.empty().with_obstacle(center, P, name or f"part_{len(self.physical)}", motion)
        cov = None if covariance is None else np.asarray(covariance, dtype=float)[None]
        return KeepOuts(self.physical.union(part), self.ellipsoids.union(self.inflation.apply(part, cov)),
                        self.meshes, self.inflation)

    def as_ellipsoids(self) -> EllipsoidSet:
        """Every keep-out as an inflated ellipsoid, meshes replaced by enclosing ellipsoids (for an MPC
        that only knows Eq. (ellcon); conservative around boxes)."""
        return self.ellipsoids.union(self.inflation.apply(self.meshes.enclosing_ellipsoids()))
