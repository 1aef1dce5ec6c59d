"""What the planners are told so that the whole robot, not only its base ball, stays clear.

The planners (and the re-timing) model the robot as a ball about its base centre. Two additions to a
leg's planning scene make their paths comfortable for the full body (the checks in
:mod:`ompl_lqr.mission.acceptance` then verify it on the flown path):

* ``planning_margin``: the legs are planned with a ball of ``robot_radius + planning_margin``; the
  checks keep using ``robot_radius``, so the flown base clears every keep-out by about the margin
  (the shortcut smoother pulls paths taut against the planning keep-outs).
* The carried part (``to_place`` legs): with the arm held at the grasp angle and the heading held,
  the part's centre sits at a fixed world offset ``d`` from the base centre. "Part + margin clear of
  placed part j" is then "base clear of part j's keep-out shifted by ``-d``", a configuration-space
  obstacle the ball planners understand. :func:`held_part_obstacles` returns one such ellipsoid per
  placed part and offset (start and goal heading), sized so that after the scene's own inflation
  (semi-axes times ``safety_factor``, then + the planning ball) it contains the part scaled by the
  safety factor and grown by the carried part's bounding radius + ``planning_margin``. Exact for a
  constant heading; a turn during the leg moves the part off the offset (the dense check catches it).
"""
from __future__ import annotations

import numpy as np

from .events import motion_doc

from ..scene import EllipsoidSet

MIN_SEMI_AXIS = 1e-3   # [m] a configuration-space obstacle smaller than the planning ball is this small


def held_part_obstacles(placed: EllipsoidSet, offsets, *, safety_factor: float, carried_radius: float,
                        margin: float, plan_radius: float) -> list[dict]:
    """Scene obstacle entries ``{name, center, P}`` (physical ellipsoids, to be inflated by the
    scene) that keep a part carried at ``base + d`` (``d`` in ``offsets``) ``margin`` clear of every
    ellipsoid of ``placed`` (physical parts, scaled by ``safety_factor`` for the check).

    Why the size is safe: the wanted set has semi-axes ``a = sf a_j + r`` (r = carried radius +
    margin; the outer Minkowski bound of :meth:`EllipsoidSet.inflated`). The entry gets semi-axes
    ``max(a - R, MIN_SEMI_AXIS) / sf`` along the same axes (R = ``plan_radius``); the scene scales
    it by sf and adds the ball R, and by the triangle inequality on support functions,
    ``|D_(a-R) u| + R |u| >= |D_a u|``, the result contains the wanted set.
    """
    wanted = placed.scaled(safety_factor).inflated(carried_radius + margin)
    out = []
    for k, d in enumerate(np.atleast_2d(np.asarray(offsets, dtype=float))):
        for i, name in enumerate(placed.names):
            w, V = np.linalg.eigh(wanted.P[i])          # P = V diag(1/a^2) V'
            a = np.maximum(1.0 / np.sqrt(w) - plan_radius, MIN_SEMI_AXIS) / safety_factor
            P = V @ np.diag(1.0 / a**2) @ V.T
            entry = {"name": f"{name}_held{k}", "center": (placed.centers[i] - d).tolist(), "P": (0.5 * (P + P.T)).tolist()}
            if placed.motions[i] is not None:      # a drifting part: its held copy drifts with it
                entry["motion"] = motion_doc(placed.motions[i])
            out.append(entry)
    return out


def distinct_offsets(offsets, tolerance: float = 0.01) -> np.ndarray:
    """The offsets (n, 3) with near-duplicates (closer than ``tolerance`` m) dropped."""
    kept: list[np.ndarray] = []
    for d in np.atleast_2d(np.asarray(offsets, dtype=float)):
        if all(np.linalg.norm(d - e) >= tolerance for e in kept):
            kept.append(d)
    return np.array(kept)
