"""The mission's acceptance checks: dense clearance of a flown path and placement error.

Clearance is the planners' model of the robot, a ball of ``robot_radius`` about the base centre,
against every keep-out active during the leg (the printer cube, every part placed before it). The
flown states are sampled, then re-sampled by linear interpolation so that consecutive positions are
at most ``step`` metres apart (and at most a quarter of the smallest keep-out length, so a thin
keep-out cannot hide between two samples). Per keep-out the minimum signed clearance [m] is
reported: the ellipsoids' certified lower bound (:meth:`EllipsoidSet.clearance`) and the cube's exact
FCL distance. Positive means the ball never touched that keep-out.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..scene import EllipsoidSet, KeepOuts, MeshKeepOuts
from ..trajectory import Trajectory


@dataclass(frozen=True)
class ClearanceReport:
    per_keepout: dict          # name -> minimum clearance [m] over the leg
    samples: int               # positions checked

    @property
    def minimum(self) -> float:
        return min(self.per_keepout.values(), default=float("inf"))

    @property
    def closest(self) -> str | None:
        return min(self.per_keepout, key=self.per_keepout.get) if self.per_keepout else None

    @property
    def ok(self) -> bool:
        return self.minimum > 0.0

    def as_dict(self) -> dict:
        return {"min_clearance_m": _finite(self.minimum), "closest_keepout": self.closest, "clear": self.ok,
                "samples": self.samples, "per_keepout_m": {k: _finite(v) for k, v in self.per_keepout.items()}}


def dense_positions(positions: np.ndarray, step: float) -> np.ndarray:
    """``positions`` (N, 3) with points inserted so neighbours are at most ``step`` apart."""
    positions = np.atleast_2d(np.asarray(positions, dtype=float))
    if len(positions) < 2:
        return positions
    seg = np.linalg.norm(np.diff(positions, axis=0), axis=1)
    pieces = np.maximum(1, np.ceil(seg / step).astype(int))
    out = [positions[:1]]
    for a, b, n in zip(positions[:-1], positions[1:], pieces):
        s = np.arange(1, n + 1)[:, None] / n
        out.append(a + s * (b - a))
    return np.vstack(out)


def flown_clearance(flown: Trajectory, keepouts: KeepOuts, step: float = 0.01,
                    position=slice(0, 3)) -> ClearanceReport:
    """Minimum clearance per keep-out of the base ball along ``flown`` (module doc)."""
    step = min(float(step), 0.25 * keepouts.smallest_length()) if len(keepouts.names) else float(step)
    pts = dense_positions(flown.x[:, position], step)
    per = {}
    ells = keepouts.ellipsoids
    for i, name in enumerate(ells.names):
        one = EllipsoidSet(ells.centers[i:i + 1], ells.P[i:i + 1], (name,))
        per[name] = float(np.min(one.clearance(pts)))
    radius = keepouts.inflation.robot_radius
    for obstacle in keepouts.meshes.obstacles:
        per[obstacle.name] = float(np.min(MeshKeepOuts([obstacle]).clearance(pts, radius)))
    return ClearanceReport(per, int(len(pts)))


def _finite(value: float):
    return float(value) if np.isfinite(value) else None
