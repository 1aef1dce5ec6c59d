"""The numbers of a sweep report: success rates per factor level with Wilson intervals, and the
severity at which success drops below a threshold. Plain lists in, plain numbers out.

A run succeeds when its status is ``ok``; the rate is over every row (a ``failed``, ``timeout``
or ``error`` run counts against it, the conservative reading).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

MAX_LEVELS = 8      # a factor with more distinct values than this is binned
BINS = 5


@dataclass(frozen=True)
class LevelStat:
    label: str
    runs: int
    ok: int
    low: float | None = None     # the level's value range (numeric factors), for severity tables
    high: float | None = None

    @property
    def rate(self) -> float:
        return self.ok / self.runs if self.runs else float("nan")

    def interval(self, z: float = 1.96) -> tuple[float, float]:
        return wilson(self.ok, self.runs, z)


def wilson(k: int, n: int, z: float = 1.96) -> tuple[float, float]:
    """The Wilson score interval of ``k`` successes in ``n`` runs (``z``: 1.96 for 95 %)."""
    if n == 0:
        return float("nan"), float("nan")
    p = k / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z / (1 + z * z / n) * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n))
    return max(0.0, centre - half), min(1.0, centre + half)


def is_numeric(values) -> bool:
    present = [v for v in values if v is not None]
    return bool(present) and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in present)


def success_by(values, ok, *, bins: int = BINS) -> list[LevelStat]:
    """Runs and successes per level of a factor: each distinct value (at most MAX_LEVELS of them),
    else ``bins`` equal-count bins of a numeric factor (labels ``[low, high]``)."""
    values, ok = list(values), [bool(o) for o in ok]
    distinct = sorted({_key(v) for v in values}, key=_order)
    if len(distinct) <= MAX_LEVELS or not is_numeric(values):
        stats = []
        for level in distinct:
            hits = [o for v, o in zip(values, ok) if _key(v) == level]
            low = float(level) if is_numeric([level]) else None
            stats.append(LevelStat(str(level), len(hits), sum(hits), low, low))
        return stats
    return _binned(np.asarray(values, float), np.asarray(ok), bins)


def _binned(x: np.ndarray, ok: np.ndarray, bins: int) -> list[LevelStat]:
    edges = np.unique(np.quantile(x, np.linspace(0.0, 1.0, bins + 1)))
    which = np.clip(np.searchsorted(edges, x, side="right") - 1, 0, len(edges) - 2)
    out = []
    for b in range(len(edges) - 1):
        mask = which == b
        out.append(LevelStat(f"[{edges[b]:.4g}, {edges[b + 1]:.4g}]", int(mask.sum()), int(ok[mask].sum()),
                             float(edges[b]), float(edges[b + 1])))
    return out


def severity_threshold(values, ok, threshold: float = 0.95, *, bins: int = BINS) -> tuple[list[LevelStat], LevelStat | None]:
    """Success per level of ``|value|`` (ascending) and the first level whose rate is below
    ``threshold`` (None: success stays at or above it everywhere)."""
    magnitudes = [abs(float(v)) for v in values]
    stats = sorted(success_by(magnitudes, ok, bins=bins), key=lambda s: s.low)
    first = next((s for s in stats if s.rate < threshold), None)
    return stats, first


def _key(value):
    return tuple(value) if isinstance(value, list) else value


def _order(value):
    return (0, float(value), "") if is_numeric([value]) else (1, 0.0, str(value))
