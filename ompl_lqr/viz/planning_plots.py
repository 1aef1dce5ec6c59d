"""Planning figures in the paper's form (matplotlib, Agg backend, files written atomically).

* :func:`plot_path_vs_smoothed` - Fig. 5: base translation and attitude of the LQR-RRT* path (blue)
  and the shortcut-smoothed path (red) per waypoint index. The smoothed path has fewer states; as in
  the paper it is "projected onto the LQR-RRT* trajectory": each smoothed state is drawn at the
  index of the planned path with the same arc-length fraction.
* :func:`plot_retimed_vs_smoothed` - Fig. 6: the re-timed LQR trajectory (green) and the smoothed
  reference (red, each waypoint at the time it became the set-point) over time, settling time marked.
* :func:`plot_benchmark` - success rate, time to first solution and cost over time per planner.
"""
from __future__ import annotations

from pathlib import Path
from typing import Sequence

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from .figures import save_figure  # noqa: E402

POSITION_LABELS = ("x [m]", "y [m]", "z [m]")
ATTITUDE_LABELS = ("roll [rad]", "pitch [rad]", "yaw [rad]")


def arc_length_index(path: np.ndarray, n_reference: int, channels: Sequence[int] = (0, 1, 2)) -> np.ndarray:
    """Abscissa of each row of ``path`` on a reference of ``n_reference`` waypoints, by arc-length fraction."""
    P = np.asarray(path, float)[:, list(channels)]
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(P, axis=0), axis=1))])
    frac = s / s[-1] if s[-1] > 0 else np.linspace(0, 1, len(P))
    return frac * (n_reference - 1)


def _groups(position, attitude):
    groups = [("Base translational states", list(position), POSITION_LABELS)]
    if attitude is not None:
        groups.append(("Base attitude", list(attitude), ATTITUDE_LABELS))
    return groups


def _label_panel(ax, name: str, xlabel: str, labels: Sequence[str]) -> None:
    ax.set_title(name)
    ax.set_xlabel(xlabel)
    ax.set_ylabel(" / ".join(labels))
    ax.grid(alpha=0.3)
    ax.legend(loc="best", fontsize=8)


def _finish(fig, title: str, out: str | Path) -> Path:
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    return save_figure(fig, out)


def plot_path_vs_smoothed(planned: np.ndarray, smoothed: np.ndarray, out: str | Path, *,
                          position: Sequence[int] = (0, 1, 2), attitude: Sequence[int] | None = (3, 4, 5),
                          title: str = "") -> Path:
    """Fig. 5 (module doc). ``planned``/``smoothed``: (N, d) planned states."""
    planned, smoothed = np.asarray(planned, float), np.asarray(smoothed, float)
    groups = _groups(position, attitude)
    fig, axes = plt.subplots(1, len(groups), figsize=(6 * len(groups), 4), squeeze=False)
    k_planned = np.arange(len(planned))
    k_smooth = arc_length_index(smoothed, len(planned), position)
    colors = ("C0", "C1", "C2")
    for ax, (name, idx, labels) in zip(axes[0], groups):
        for c, i, lab in zip(colors, idx, labels):
            ax.plot(k_planned, planned[:, i], color="tab:blue", lw=1.2, label="LQR-RRT*" if i == idx[0] else None)
            ax.plot(k_smooth, smoothed[:, i], color="tab:red", lw=1.4, marker=".", ms=4,
                    label="smoothed" if i == idx[0] else None)
            ax.annotate(lab.split()[0], (k_planned[-1], planned[-1, i]), fontsize=8, color=c,
                        xytext=(3, 0), textcoords="offset points")
        _label_panel(ax, name, "waypoint index", labels)
    return _finish(fig, title, out)


def plot_retimed_vs_smoothed(t: np.ndarray, retimed: np.ndarray, waypoint_times: np.ndarray,
                             waypoints: np.ndarray, settling_time: float, out: str | Path, *,
                             position: Sequence[int] = (0, 1, 2), attitude: Sequence[int] | None = (3, 4, 5),
                             title: str = "") -> Path:
    """Fig. 6 (module doc). ``retimed`` (K, d) at times ``t``; ``waypoints`` (M, d) active from
    ``waypoint_times`` (M,); all in the same (planned) coordinates."""
    retimed, waypoints = np.asarray(retimed, float), np.asarray(waypoints, float)
    # hold the last set-point to the end of the response
    waypoint_times = np.append(np.asarray(waypoint_times, float), t[-1])
    waypoints = np.vstack([waypoints, waypoints[-1:]])
    groups = _groups(position, attitude)
    fig, axes = plt.subplots(1, len(groups), figsize=(6 * len(groups), 4), squeeze=False)
    for ax, (name, idx, labels) in zip(axes[0], groups):
        for i in idx:
            ax.plot(t, retimed[:, i], color="tab:green", lw=1.4, label="LQR (re-timed)" if i == idx[0] else None)
            ax.step(waypoint_times, waypoints[:, i], where="post", color="tab:red", lw=1.0, alpha=0.8,
                    label="smoothed reference" if i == idx[0] else None)
        if np.isfinite(settling_time):
            ax.axvline(settling_time, color="k", ls="--", lw=1.0, label=f"settling time {settling_time:.2f} s")
        _label_panel(ax, name, "time [s]", labels)
    return _finish(fig, title, out)


def plot_benchmark(summary: dict, progress: dict, out: str | Path, *, title: str = "") -> Path:
    """Three panels: success rate, time to first solution (box plot) and best cost over time.

    ``summary``: planner -> {"success_rate": float, "first_solution_times": [s, ...]};
    ``progress``: planner -> (times (n,), costs (n,)) median best cost over time (may be empty).
    """
    names = list(summary)
    fig, axes = plt.subplots(1, 3, figsize=(16, 4.5))
    x = np.arange(len(names))
    axes[0].bar(x, [summary[n]["success_rate"] for n in names], color="tab:blue")
    axes[0].set_ylim(0, 1.05)
    axes[0].set_ylabel("success rate")
    data = [[v for v in summary[n]["first_solution_times"] if np.isfinite(v)] or [np.nan] for n in names]
    axes[1].boxplot(data)
    axes[1].set_ylabel("time to first solution [s]")
    for ax in axes[:2]:
        ax.set_xticks(x + (1 if ax is axes[1] else 0), names, rotation=30, ha="right", fontsize=8)
        ax.grid(alpha=0.3, axis="y")
    for n in names:
        if n in progress and len(progress[n][0]):
            axes[2].plot(progress[n][0], progress[n][1], label=n)
    axes[2].set_xlabel("time [s]")
    axes[2].set_ylabel("best cost (median over runs)")
    axes[2].grid(alpha=0.3)
    if axes[2].lines:
        axes[2].legend(fontsize=8)
    else:
        axes[2].text(0.5, 0.5, "no progress data", ha="center", va="center", transform=axes[2].transAxes)
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    return save_figure(fig, out)
