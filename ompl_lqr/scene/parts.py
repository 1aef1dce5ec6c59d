"""Where the assembled parts go: the paper's "pyramid-like structure with 10 ellipsoids".

We stack spheres the way oranges stack (a tetrahedral pyramid on a triangular lattice): a bottom
layer with ``levels`` parts per side, each layer above one part shorter per side and resting in the
hollows of the one below. Three levels give 6 + 3 + 1 = 10 parts, the paper's count. Mission files
and shipped scenes both call :func:`pyramid_layout` so the geometry is defined once.
"""
from __future__ import annotations

import numpy as np

from ..validation import as_array
from ..errors import InputError
from ._args import positive


def pyramid_layout(base_center=(0.0, 0.0, 0.0), spacing: float = 0.25, levels: int = 3) -> np.ndarray:
    """Part centres (n, 3) in assembly order (bottom layer first), n = levels (levels+1) (levels+2) / 6.

    ``spacing`` is the centre distance of touching neighbours (in and between layers); the bottom
    layer lies in the plane z = base_center[2] with its centroid at ``base_center``; layers stack
    along +z, each ``spacing * sqrt(2/3)`` above the last.
    """
    c = as_array(base_center, "base_center", (3,))
    d = positive(spacing, "spacing")
    if int(levels) != levels or levels < 1:
        raise InputError("levels", levels, "must be a positive integer")
    centres = []
    for k in range(int(levels)):
        side = int(levels) - k
        for i in range(side):
            for j in range(side - i):
                centres.append([i + 0.5 * j + 0.5 * k, np.sqrt(3) / 2 * j + np.sqrt(3) / 6 * k, np.sqrt(2 / 3) * k])
    pts = d * np.asarray(centres)
    bottom = pts[: levels * (levels + 1) // 2]
    return pts - np.r_[bottom[:, :2].mean(axis=0), 0.0] + c
