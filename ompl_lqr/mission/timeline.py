"""The whole mission on one clock: the flown states of every leg back to back, and where each part
is at any time (hidden, waiting at the printer, carried by the end-effector, placed). The 3D replay
and the Fig. 8 snapshots both read it.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

HIDDEN, WAITING, CARRIED, PLACED = "hidden", "waiting", "carried", "placed"


@dataclass
class PartEvents:
    index: int
    layer: int
    target: np.ndarray
    pickup: np.ndarray
    printed_at: float = np.inf     # appears at the printer
    grasped_at: float = np.inf     # attached to the end-effector
    released_at: float = np.inf    # detached at its place
    placed_at: np.ndarray | None = None


@dataclass
class Timeline:
    legs: list = field(default_factory=list)     # (t0, flown Trajectory, leg index, kind, part)
    parts: list = field(default_factory=list)    # PartEvents

    @property
    def end_time(self) -> float:
        if not self.legs:
            return 0.0
        t0, traj = self.legs[-1][:2]
        return t0 + traj.duration

    def add_leg(self, flown, index: int, kind: str, part: int) -> float:
        """Append a flown leg; returns its start time on the mission clock."""
        t0 = self.end_time
        self.legs.append((t0, flown, index, kind, part))
        return t0

    def samples(self, max_step: float | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(t, x, leg) over the mission; ``max_step`` thins the samples to at least that spacing [s]
        (every leg's first and last sample are kept)."""
        ts, xs, ls = [], [], []
        for t0, traj, index, _, _ in self.legs:
            keep = np.arange(len(traj))
            if max_step:
                local = traj.t - traj.t[0]
                keep = np.unique(np.r_[np.searchsorted(local, np.arange(0.0, local[-1], max_step)), len(traj) - 1])
            t = t0 + traj.t[keep] - traj.t[0]
            if ts and t[0] <= ts[-1][-1] + 1e-9:   # a leg starts where the last one ended: one sample
                keep, t = keep[1:], t[1:]
            ts.append(t)
            xs.append(traj.x[keep])
            ls.append(np.full(keep.size, index))
        if not ts:
            return np.zeros(0), np.zeros((0, 0)), np.zeros(0, dtype=int)
        return np.concatenate(ts), np.vstack(xs), np.concatenate(ls)

    def state_at(self, t: float) -> np.ndarray:
        for t0, traj, *_ in self.legs:
            if t <= t0 + traj.duration:
                return traj.state_at(traj.t[0] + max(t - t0, 0.0))
        t0, traj = self.legs[-1][:2]
        return traj.x[-1].copy()

    def part_states(self, t: float, end_effector: np.ndarray) -> list[tuple[str, np.ndarray]]:
        """(status, centre) of every part at time ``t``, given the end-effector position then."""
        out = []
        for p in self.parts:
            if t >= p.released_at and p.placed_at is not None:
                out.append((PLACED, p.placed_at))
            elif t >= p.grasped_at:
                out.append((CARRIED, np.asarray(end_effector, dtype=float)))
            elif t >= p.printed_at:
                out.append((WAITING, p.pickup))
            else:
                out.append((HIDDEN, p.pickup))
        return out

    def layer_done_time(self, layer: int) -> float | None:
        """When the last part of ``layer`` was released (None if the layer is unfinished)."""
        times = [p.released_at for p in self.parts if p.layer == layer]
        return max(times) if times and all(np.isfinite(times)) else None
