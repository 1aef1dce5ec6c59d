"""Figures of a sweep report (matplotlib, Agg backend, files written atomically): success rate per
factor level, clearance distribution, controller solve-time CDF, a metric against a factor."""
from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from .figures import save_figure  # noqa: E402


def plot_success_by_factor(stats: dict, out: str | Path) -> Path:
    """One bar chart per factor: success rate per level with its 95 % Wilson interval.
    ``stats``: factor name -> list of :class:`~ompl_lqr.sweep.analysis.LevelStat`."""
    n = max(1, len(stats))
    fig, axes = plt.subplots(1, n, figsize=(4.2 * n, 3.6), squeeze=False)
    for ax, (name, levels) in zip(axes[0], stats.items()):
        rates = np.array([s.rate for s in levels])
        lo_hi = np.array([s.interval() for s in levels]).reshape(-1, 2)
        x = np.arange(len(levels))
        ax.bar(x, 100 * rates, color="#4c72b0")
        ax.errorbar(x, 100 * rates, yerr=100 * np.abs(lo_hi.T - rates), fmt="none", ecolor="k", capsize=3)
        ax.axhline(95, color="#c44e52", lw=0.8, ls="--")
        ax.set_xticks(x, [s.label for s in levels], rotation=30, ha="right", fontsize=8)
        ax.set_ylim(0, 105)
        ax.set_title(name, fontsize=10)
        ax.set_ylabel("success [%]")
    fig.tight_layout()
    return save_figure(fig, out)


def plot_clearance(clearances: dict, out: str | Path) -> Path:
    """Histograms of the per-run smallest clearance, one per body. ``clearances``: name -> values [m]."""
    fig, ax = plt.subplots(figsize=(6.5, 3.8))
    kept = {name: np.asarray([v for v in values if v is not None and np.isfinite(v)], float)
            for name, values in clearances.items()}
    every = np.concatenate([v for v in kept.values() if v.size] or [np.zeros(1)])
    edges = np.histogram_bin_edges(every, bins=min(40, max(10, every.size // 5)))   # one set of bins for all
    for name, values in kept.items():
        if values.size:
            ax.hist(values, bins=edges, alpha=0.55, label=name)
    ax.axvline(0.0, color="#c44e52", lw=1.0)
    ax.set_xlabel("smallest clearance in the run [m]")
    ax.set_ylabel("runs")
    ax.legend(fontsize=8)
    fig.tight_layout()
    return save_figure(fig, out)


def plot_solve_time_cdf(times: dict, deadline_ms: float | None, out: str | Path) -> Path:
    """Empirical CDF of every control step's solve time, one curve per group. ``times``: label -> ms."""
    fig, ax = plt.subplots(figsize=(6.5, 3.8))
    for label, values in times.items():
        values = np.sort(np.asarray(values, float))
        if values.size:
            ax.step(values, np.arange(1, values.size + 1) / values.size, where="post", label=f"{label} ({values.size} steps)")
    if deadline_ms:
        ax.axvline(deadline_ms, color="#c44e52", lw=1.0, ls="--", label=f"control period {deadline_ms:g} ms")
    ax.set_xscale("log")
    ax.set_xlabel("solve time [ms]")
    ax.set_ylabel("fraction of steps")
    ax.legend(fontsize=8)
    ax.grid(True, which="both", alpha=0.3)
    fig.tight_layout()
    return save_figure(fig, out)


def plot_metric_vs_factor(x, y, ok, xlabel: str, ylabel: str, out: str | Path, limit: float | None = None) -> Path:
    """A metric against a numeric factor, successful runs blue, the others red."""
    x, y, ok = (np.asarray(a, dtype=float) for a in (x, y, ok))
    fig, ax = plt.subplots(figsize=(6.0, 3.8))
    good = ok > 0.5
    ax.scatter(x[good], y[good], s=12, color="#4c72b0", label="success")
    if (~good).any():
        ax.scatter(x[~good], y[~good], s=14, color="#c44e52", marker="x", label="not a success")
    if limit is not None:
        ax.axhline(limit, color="k", lw=0.8, ls="--", label=f"tolerance {limit:g}")
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.legend(fontsize=8)
    fig.tight_layout()
    return save_figure(fig, out)
