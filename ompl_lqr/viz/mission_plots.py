"""Fig. 8 of the paper: six 3D snapshots of the assembly (matplotlib, Agg backend).

(a) motion to the first part, (b) its manipulation (grasped, on the way to the site), (c) its
placement and the motion back to the printer, (d) the bottom layer formed, (e) the second layer
formed, (f) the finished structure. Each panel draws the printer cube, the parts (orange waiting,
yellow carried, grey placed), the robot's base box and arm at that instant, the path flown so far
(green) and the current leg's plan (blue, dashed). A stage the mission did not reach says so.
"""
from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from mpl_toolkits.mplot3d.art3d import Poly3DCollection  # noqa: E402

from .figures import save_figure  # noqa: E402

PART_COLORS = {"waiting": "#f39c12", "carried": "#f1c40f", "placed": "#7f8c8d"}
CAPTIONS = ("(a) motion to first part", "(b) manipulation of first part",
            "(c) placement of part and motion back to 3D printer", "(d) bottom layer of structure",
            "(e) second layer of structure", "(f) the finished structure")


def snapshot_times(timeline) -> list[float | None]:
    """The six instants of Fig. 8 on the mission clock (None: the mission never got there)."""
    legs = {(kind, part): (t0, traj.duration) for t0, traj, _, kind, part in timeline.legs}

    def at(kind, part, fraction):
        if (kind, part) not in legs:
            return None
        t0, d = legs[(kind, part)]
        return t0 + fraction * d

    c = at("to_printer", 1, 0.5)
    if c is None and ("release", 0) in legs:
        c = at("release", 0, 1.0)
    finished = timeline.end_time if timeline.parts and all(np.isfinite(p.released_at) for p in timeline.parts) else None
    return [at("to_printer", 0, 0.5), at("to_place", 0, 0.3), c,
            timeline.layer_done_time(0), timeline.layer_done_time(1), finished]


def plot_snapshots(timeline, robot, scenario, out: str | Path, *, plans: dict | None = None,
                   base_size=(0.32, 0.32, 0.32)) -> Path:
    """Write Fig. 8 (2 x 3 panels). ``plans``: leg index -> planned/smoothed Trajectory (optional)."""
    times = snapshot_times(timeline)
    fig = plt.figure(figsize=(15, 9))
    lo, hi = _extent(timeline, scenario)
    for k, (caption, t) in enumerate(zip(CAPTIONS, times)):
        ax = fig.add_subplot(2, 3, k + 1, projection="3d")
        ax.set_title(caption, fontsize=10)
        _draw_printer(ax, scenario.printer)
        if t is None:
            ax.text2D(0.5, 0.5, "not reached", transform=ax.transAxes, ha="center", color="grey")
        else:
            _draw_instant(ax, timeline, robot, scenario, float(t), plans or {}, base_size)
        ax.set_xlim(lo[0], hi[0])
        ax.set_ylim(lo[1], hi[1])
        ax.set_zlim(lo[2], hi[2])
        ax.set_box_aspect(hi - lo)
        ax.set_xlabel("x [m]", fontsize=8)
        ax.set_ylabel("y [m]", fontsize=8)
        ax.set_zlabel("z [m]", fontsize=8)
        ax.tick_params(labelsize=7)
        ax.view_init(elev=25, azim=-60)
    fig.suptitle(f"Trajectory snapshots of the on-orbit assembly ({scenario.name})")
    fig.tight_layout()
    return save_figure(fig, out)


def _extent(timeline, scenario) -> tuple[np.ndarray, np.ndarray]:
    _, xs, _ = timeline.samples()
    pts = [np.asarray(scenario.printer.center) + s * scenario.printer.size / 2 for s in (-1, 1)]
    pts += [p.target for p in timeline.parts]
    if len(xs):
        pts += list(xs[:, :3])
    pts = np.asarray(pts)
    lo, hi = pts.min(axis=0) - 0.35, pts.max(axis=0) + 0.35
    return lo, hi


def _draw_instant(ax, timeline, robot, scenario, t: float, plans: dict, base_size) -> None:
    x = timeline.state_at(t)
    ee = robot.end_effector_position(x)
    for status, centre in timeline.part_states(t, ee):
        if status in PART_COLORS:
            _ellipsoid(ax, centre, scenario.part.semi_axes, PART_COLORS[status])
    ts, xs, legs = timeline.samples()
    done = ts <= t
    ax.plot(xs[done, 0], xs[done, 1], xs[done, 2], color="tab:green", lw=1.2)
    current = legs[done][-1] if done.any() else None
    plan = plans.get(int(current)) if current is not None else None
    if plan is not None:
        ax.plot(plan.x[:, 0], plan.x[:, 1], plan.x[:, 2], color="tab:blue", ls="--", lw=1.0)
    placements = robot.body_placements(x)
    T = placements.get("base_link")
    if T is not None:
        _box(ax, T[:3, 3], T[:3, :3], base_size, "#3498db")
    chain = [T[:3, 3]] + [placements[n][:3, 3] for n in ("arm_proximal_link", "arm_distal_link", "end_effector")
                          if n in placements]
    chain = np.asarray(chain)
    ax.plot(chain[:, 0], chain[:, 1], chain[:, 2], color="#e74c3c", lw=3)
    ax.text2D(0.02, 0.95, f"t = {t:.1f} s", transform=ax.transAxes, fontsize=8)


def _draw_printer(ax, printer) -> None:
    _box(ax, np.asarray(printer.center), np.eye(3), (printer.size,) * 3, "#2c3e50", alpha=0.35)


def _box(ax, centre, R, size, color, alpha=0.7) -> None:
    s = np.asarray(size, dtype=float) / 2
    corners = np.array([[a, b, c] for a in (-1, 1) for b in (-1, 1) for c in (-1, 1)]) * s
    v = centre + corners @ np.asarray(R).T
    faces = [[0, 1, 3, 2], [4, 5, 7, 6], [0, 1, 5, 4], [2, 3, 7, 6], [0, 2, 6, 4], [1, 3, 7, 5]]
    ax.add_collection3d(Poly3DCollection([v[f] for f in faces], facecolor=color, edgecolor="k",
                                         linewidths=0.3, alpha=alpha))


def _ellipsoid(ax, centre, semi_axes, color) -> None:
    u, v = np.meshgrid(np.linspace(0, 2 * np.pi, 16), np.linspace(0, np.pi, 9))
    a = np.asarray(semi_axes, dtype=float)
    ax.plot_surface(centre[0] + a[0] * np.cos(u) * np.sin(v), centre[1] + a[1] * np.sin(u) * np.sin(v),
                    centre[2] + a[2] * np.cos(v), color=color, linewidth=0, alpha=0.9, shade=True)
