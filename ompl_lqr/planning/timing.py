"""Time-aware collision checks for LQR-RRT* among moving keep-outs (scene ``motion``).

Every tree node carries its arrival time: the root arrives at the problem's start time t0 (the
checker's ``start_time``) and an edge of k LQR steps of ``dt`` takes k dt, so the state j of an edge
leaving a node that arrives at t is there at t + j dt, and the robot moves along the straight
segment between two states linearly in time (the same polyline the static check samples).

:class:`TimedChecker` splits the keep-outs once:

* the **static** part (meshes, ellipsoids without a schedule, the workspace box) is checked exactly
  as a time-free :class:`~.validity.PositionChecker` does (points sampled finer than the smallest
  keep-out), so a static scene never builds a TimedChecker and pays nothing;
* the **moving** ellipsoids are checked per segment in closed form at the times the robot is there
  (:func:`~ompl_lqr.scene.clearance.moving_segment_values`: the relative motion is straight between
  the schedules' waypoints, so nothing is sampled and no keep-out can pass between two checks);
* a goal node must stay free after arrival while the robot holds there
  (:func:`~ompl_lqr.scene.clearance.hold_values`: every later time, extrapolated schedules included).

:func:`subtree_segments` lists the edges below a node, so a rewire that shifts their arrival times
re-checks them all in one call (:meth:`TimedChecker.shift_free`).
"""
from __future__ import annotations

import numpy as np

from ..scene.clearance import is_moving
from ..scene.moving import hold_values, moving_segment_values, split_moving
from .validity import PositionChecker

__all__ = ["TimedChecker", "split_moving", "subtree_segments"]


class TimedChecker:
    """The time-aware checks of trajectories of planned states stepped at ``dt`` (module doc).

    ``checker``: the problem's time-free PositionChecker (its position indices, workspace and
    resolution are kept for the static part). Build it with :meth:`for_checker`, which gives None
    when nothing moves."""

    def __init__(self, checker: PositionChecker, dt: float):
        static, self.moving = split_moving(checker.keepouts)
        self.checker, self.dt = checker, float(dt)
        self.static = PositionChecker(static, checker.position_indices, resolution=checker.resolution,
                                      pad=checker.pad, start_time=checker.start_time)
        self.static.low, self.static.high = checker.low, checker.high      # the same workspace box

    @classmethod
    def for_checker(cls, checker: PositionChecker, dt: float) -> "TimedChecker | None":
        keepouts = checker.keepouts
        return cls(checker, dt) if keepouts is not None and is_moving(keepouts) else None

    # ------------------------------------------------------------------ trajectories
    def moving_values(self, states, t0, steps=None) -> np.ndarray:
        """(m, N) exact minimum constraint value of the moving keep-outs per segment of the
        trajectories ``states`` (m, N+1, d) starting at times ``t0`` (m,) (+inf past ``steps``)."""
        X = np.asarray(states, float)
        m, n1 = X.shape[:2]
        if n1 == 1:   # a single state: the point at its instant
            P = self.checker.positions(X[:, 0])
            t = np.broadcast_to(np.asarray(t0, float), (m,))
            return moving_segment_values(self.moving, P, P, t, t)[:, None]
        P = self.checker.positions(X)
        k = np.arange(n1 - 1)
        ta = np.broadcast_to(np.asarray(t0, float), (m,))[:, None] + self.dt * k[None]
        live = np.ones((m, n1 - 1), bool) if steps is None else k[None] < np.asarray(steps)[:, None]
        out = np.full((m, n1 - 1), np.inf)
        if live.any():
            out[live] = moving_segment_values(self.moving, P[:, :-1][live], P[:, 1:][live], ta[live],
                                              ta[live] + self.dt)
        return out

    def first_collision(self, states, t0, steps=None) -> np.ndarray:
        """Like :meth:`PositionChecker.first_collision` (index of the first colliding segment, N if
        none, -1 for a colliding start), the moving keep-outs checked at the times t0 + k dt."""
        X = np.asarray(states, float)
        single = X.ndim == 2
        X = X[None] if single else X
        first = np.atleast_1d(self.static.first_collision(X))
        hit = self.moving_values(X, np.atleast_1d(t0), steps) < 0.0
        if X.shape[1] == 1:
            first = np.where(hit[:, 0], -1, first)
        else:
            first = np.where(hit.any(axis=1), np.minimum(first, np.argmax(hit, axis=1)), first)
        return first[0] if single else first

    def trajectories_free(self, states, t0, steps=None) -> np.ndarray:
        """(m,) the whole trajectory (m, N+1, d) is free at its times (segments past ``steps[i]``,
        the padding of a batch of steers, are not checked against the moving keep-outs)."""
        X = np.asarray(states, float)
        X = X[None] if X.ndim == 2 else X
        free = self.static.trajectories_free(X)
        if free.any():
            free[free] = (self.moving_values(X[free], np.broadcast_to(np.asarray(t0, float), (len(X),))[free],
                                             None if steps is None else np.asarray(steps)[free]) >= 0.0).all(axis=1)
        return free

    # ------------------------------------------------------------------ goal and rewires
    def hold_free(self, X, t) -> np.ndarray:
        """(n,) states (n, d) stay free from their arrival times ``t`` on (the robot holds there)."""
        P = self.checker.positions(np.atleast_2d(np.asarray(X, float)))
        return hold_values(self.moving, P, t) >= 0.0

    def rewire_free(self, tree, j: int, step: int) -> bool:
        """Node j's subtree may arrive ``step - tree.step[j]`` steps later (a rewire): every edge
        below j clears the moving keep-outs at the shifted times and every goal node in it still
        holds (j's own new edge is checked by the caller). No shift, nothing to check."""
        shift = int(step) - int(tree.step[j])
        if shift == 0:
            return True
        segments, nodes = subtree_segments(tree, j, self.checker.positions)
        if not self.shift_free(segments, shift * self.dt):
            return False
        goals = [k for k in nodes if tree.at_goal[k]]
        return not goals or bool(np.all(self.hold_free(tree.X[goals], tree.time(np.array(goals)) + shift * self.dt)))

    def shift_free(self, segments: tuple[np.ndarray, np.ndarray, np.ndarray], shift: float) -> bool:
        """The edges ``segments`` = (A (S, 3), B (S, 3), ta (S,)) (:func:`subtree_segments`) still
        clear the moving keep-outs when every one starts ``shift`` seconds later (the static part
        does not depend on time)."""
        A, B, ta = segments
        if not len(A):
            return True
        t = ta + shift
        return bool(np.all(moving_segment_values(self.moving, A, B, t, t + self.dt) >= 0.0))


def subtree_segments(tree, j: int, positions) -> tuple[tuple[np.ndarray, np.ndarray, np.ndarray], list[int]]:
    """((A, B, ta): the position segments of every edge below node ``j`` (not j's own edge) with
    their current start times, the subtree's nodes (j first)). ``positions`` maps states to (.., 3)."""
    nodes, stack = [], [j]
    while stack:
        k = stack.pop()
        nodes.append(k)
        stack.extend(tree.children[k])
    A, B, ta = [], [], []
    for k in nodes[1:]:
        xs = tree.edges[k][0]
        if len(xs) < 2:
            continue
        P = positions(xs)
        A.append(P[:-1])
        B.append(P[1:])
        ta.append(tree.time(int(tree.parent[k])) + tree.dt * np.arange(len(xs) - 1))
    if not A:
        return (np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0)), nodes
    return (np.vstack(A), np.vstack(B), np.concatenate(ta)), nodes
