"""Settling time, the paper's figure of merit for a re-timed leg (its 3.40 s).

The settling time (:func:`settling_time`) is the first time T after
which every monitored channel i stays inside its band around the goal for the rest of the response,

    |x_i(t) - x_goal,i| <= max(fraction * |x_goal,i - x_i(0)|, atol)   for all t >= T,

default ``fraction`` = 2 % (the usual 2 % settling time) and ``atol`` = 1 cm / 0.01 rad so that a
channel that barely moves is not held to a band of zero width. The exit crossing is located by
linear interpolation between samples. A response that never settles has T = inf.
"""
from __future__ import annotations

from typing import Sequence

import numpy as np

from ..errors import InputError
from ..validation import as_array


def settling_time(t, x, x_goal, *, x_start=None, fraction: float = 0.02, atol=0.01,
                  channels: Sequence[int] | None = None) -> float:
    """Time (from ``t[0]``) after which every channel stays within its band (module doc); inf if never."""
    t = as_array(t, "t", (None,))
    x = as_array(x, "x", (t.size, None))
    goal = as_array(x_goal, "x_goal", (x.shape[1],))
    start = x[0] if x_start is None else as_array(x_start, "x_start", (x.shape[1],))
    if not 0.0 < fraction < 1.0:
        raise InputError("fraction", fraction, "must be in (0, 1)")
    idx = np.arange(x.shape[1]) if channels is None else np.asarray(channels, dtype=int)
    err = np.abs(x[:, idx] - goal[idx])
    band = np.maximum(fraction * np.abs(goal[idx] - start[idx]), np.broadcast_to(np.asarray(atol, float), idx.shape))
    outside = err > band
    settled_at = t[0]
    for j in range(idx.size):
        out = np.flatnonzero(outside[:, j])
        if out.size == 0:
            continue
        k = out[-1]
        if k == t.size - 1:
            return float("inf")
        # linear interpolation of |e| between the last sample outside and the first inside
        e0, e1 = err[k, j], err[k + 1, j]
        w = (e0 - band[j]) / (e0 - e1) if e0 != e1 else 1.0
        settled_at = max(settled_at, t[k] + w * (t[k + 1] - t[k]))
    return float(settled_at - t[0])
