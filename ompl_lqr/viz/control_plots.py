"""The paper's Fig. 7: base translation, base attitude and manipulator states, reference vs flown."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from .figures import save_figure
from ..trajectory import Trajectory

GROUPS = (("Base translation [m]", "position", ("x", "y", "z")),
          ("Base attitude [rad]", "attitude", ("roll", "pitch", "yaw")),
          ("Manipulator [rad]", "joints", None))


def plot_tracking(flown: Trajectory, reference: Trajectory, path: str | Path, layout, *, title: str | None = None,
                  keepout_margin: np.ndarray | None = None) -> Path:
    """Write a PNG (or any matplotlib format by suffix) with one panel per state group; solid lines
    are flown, dashed the reference. ``keepout_margin`` (per flown sample) adds a fourth panel."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    n_panels = 3 + (keepout_margin is not None)
    fig, axes = plt.subplots(n_panels, 1, figsize=(8, 2.4 * n_panels), sharex=True)
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for ax, (label, group, names) in zip(axes, GROUPS):
        idx = np.arange(layout.nx)[getattr(layout, group)]
        names = names or [f"q{i + 1}" for i in range(idx.size)]
        for j, (i, name) in enumerate(zip(idx, names)):
            c = colors[j % len(colors)]
            ax.plot(flown.t, flown.x[:, i], color=c, label=f"{name}")
            ax.plot(reference.t, reference.x[:, i], color=c, linestyle="--", linewidth=1.0)
        ax.set_ylabel(label)
        ax.grid(True, alpha=0.3)
        ax.legend(loc="best", fontsize=8, ncol=len(names))
    if keepout_margin is not None:
        ax = axes[3]
        ax.plot(flown.t, keepout_margin, color="k")
        ax.axhline(0.0, color="r", linewidth=0.8)
        ax.set_ylabel("keep-out margin")
        ax.grid(True, alpha=0.3)
    axes[-1].set_xlabel("time [s]")
    axes[0].set_title(title or "reference (dashed) vs flown (solid)")
    fig.tight_layout()
    return save_figure(fig, path)
