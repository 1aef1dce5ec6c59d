"""Corridor guidance for LQR-RRT* in narrow spaces (the ``lqr_rrtstar_guided`` configuration).

Uniform sampling rarely lands in a window with a few centimetres of play, and an LQR extension
aimed at a far sample is cut at the first wall. Free-space connectivity is cheap to find in the 3-D
space of base positions (the robot is a ball about its base centre), so the planner first finds a
corridor (:func:`~.corridor.find_corridor`: seeded RRT-Connect + shortcuts) and then:

* **centres it** (:func:`build_guide`): the polyline densified every ``corridor_step`` metres, each
  interior point moved within the plane across the corridor to the candidate of largest clearance
  (capped, so points already clear stay put; a move that makes a segment collide is undone);
* **seeds the tree** along it (:func:`seed_tree`, ``corridor_seed``): a chain of rest-to-rest LQR
  steers from the root through the waypoints to the goal, every edge feasible (reached, inside the
  input limits) and collision-checked like any other edge, also flown on the nonlinear model, each
  step as far along the corridor as works (halving one that fails). The chain
  gives a first exact solution at the cost of ~one steer per waypoint; RRT* then improves it;
* **samples near it** (:meth:`Guide.place`, a share ``corridor_bias`` of the samples): a point
  uniform along the centred polyline plus a Gaussian of standard deviation ``corridor_spread`` (null:
  half the local clearance, so samples crowd where the passage is tight), the attitude interpolated
  start -> goal by the progress along the corridor (not along the straight start -> goal segment).

Attitudes do not change collisions (the ball model), so the corridor is positions only; waypoint
attitudes follow the start -> goal interpolation by progress.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import OmplLqrError
from ..scene.clearance import densify_polyline, points_clearance
from .corridor import Corridor, find_corridor

CLEARANCE_CAP = 0.3        # m: centring stops improving a waypoint beyond this clearance
OFFSET_RADII = (0.02, 0.04, 0.07, 0.1, 0.15, 0.2, 0.3)   # m: candidate moves across the corridor
OFFSET_ANGLES = 8
SPREAD_LIMITS = (0.01, 0.5)  # m: bounds on the clearance-based sampling spread
MAX_HALVINGS = 6             # chain steps halved at most this often in a row
JUMPS = (16, 8, 4, 2, 1)     # waypoints a chain step tries to skip ahead, farthest first


@dataclass(frozen=True)
class Guide:
    """A centred corridor: waypoints (K, 3) from the start to the goal position, their clearance
    (K,) and progress (K,) in [0, 1]; the planned-state indices of the position; the start and goal
    attitudes (None without attitude) for the interpolation."""

    corridor: Corridor
    points: np.ndarray
    clearance: np.ndarray
    progress: np.ndarray
    position: np.ndarray
    attitude: np.ndarray
    a0: np.ndarray | None
    a1: np.ndarray | None
    spread: float | None

    def attitude_at(self, s: float) -> np.ndarray | None:
        """The start -> goal attitude interpolated at progress ``s``."""
        return None if self.a0 is None else self.a0 + s * (self.a1 - self.a0)

    def place(self, x: np.ndarray, rng: np.random.Generator, band: float | None, low, high) -> None:
        """Overwrite sample ``x``'s position with a point near the corridor (module doc) and, when the
        start and goal attitudes differ, its attitude with the interpolation at that progress
        (+- ``band``, clipped to [low, high] of the attitude)."""
        K = self.points.shape[0]
        k = int(rng.integers(0, K - 1)) if K > 1 else 0
        u = float(rng.random())
        k1 = min(k + 1, K - 1)
        p = self.points[k] + u * (self.points[k1] - self.points[k])
        sigma = self.spread if self.spread is not None else float(
            np.clip(0.5 * min(self.clearance[k], self.clearance[k1]), *SPREAD_LIMITS))
        p = p + rng.normal(0.0, sigma, 3)
        x[self.position] = p[: self.position.size]
        if self.a0 is not None and np.any(self.a0 != self.a1):
            s = self.progress[k] + u * (self.progress[k1] - self.progress[k])
            jitter = rng.uniform(-band, band, self.a0.size) if band is not None else 0.0
            x[self.attitude] = np.clip(self.attitude_at(s) + jitter, low, high)


def position_box(space, checker) -> tuple[np.ndarray, np.ndarray]:
    """(low (3,), high (3,)) of the base position: the planning bounds of the position coordinates
    (padded axes fixed at the checker's pad) inside the checker's workspace."""
    idx = checker.position_indices
    low, high = checker.pad.astype(float).copy(), checker.pad.astype(float).copy()
    low[: idx.size], high[: idx.size] = space.low[idx], space.high[idx]
    return np.maximum(low, checker.low), np.minimum(high, checker.high)


def build_guide(planner, stop=None) -> Guide | None:
    """The centred corridor from the planner's root to its goal (None without a goal state or when
    the search fails within ``corridor_iterations``); ``stop()`` ends the search early."""
    sp, ck = planner.space, planner.checker
    if planner._goal_x is None:
        return None
    start, goal = ck.positions(planner.nodes.X[0]), ck.positions(planner._goal_x)
    low, high = position_box(sp, ck)
    corridor = find_corridor(ck.points_free, ck.segments_free, start, goal, low, high, rng=planner.rng,
                             max_iterations=planner.corridor_iterations, stop=stop)
    if corridor is None:
        return None
    dense = densify_polyline(corridor.points, planner.corridor_step)
    free_axes = np.zeros(3, bool)
    free_axes[: ck.position_indices.size] = True
    points = centre(dense, ck, low, high, free_axes)
    clearance = _clearance(points, ck, low, high, free_axes)
    seg = np.linalg.norm(np.diff(points, axis=0), axis=1)
    cum = np.r_[0.0, np.cumsum(seg)]
    att = sp.attitude_indices
    a0 = planner.nodes.X[0][att].copy() if att.size else None
    a1 = planner._goal_x[att].copy() if att.size else None
    return Guide(corridor, points, clearance, cum / max(cum[-1], 1e-12), ck.position_indices, att, a0, a1,
                 planner.corridor_spread)


def _clearance(P, checker, low, high, free_axes) -> np.ndarray:
    """(N,) clearance of base positions: to the keep-outs (the compiled closed form when there is
    one) and to the workspace faces of the free axes."""
    test = checker._point_test
    if checker.keepouts is None:
        c = np.full(P.shape[0], np.inf)
    elif test is not None:
        c = test.clearance(P)
    else:
        c = points_clearance(checker.keepouts, P, checker.snapshot)   # moving keep-outs: where they start
    walls = np.minimum(P - low, high - P)[:, free_axes]
    return np.minimum(c, walls.min(axis=1)) if walls.size else c


def centre(points: np.ndarray, checker, low, high, free_axes) -> np.ndarray:
    """Each interior point of the free polyline ``points`` (K, 3) moved across the corridor (in the
    plane normal to it, free axes only) to the candidate of largest clearance up to CLEARANCE_CAP
    (ties: the smaller move); moves that make a segment collide are undone, so the result is free."""
    P = np.asarray(points, float)
    K = P.shape[0]
    if K <= 2:
        return P.copy()
    t = P[2:] - P[:-2]
    t /= np.maximum(np.linalg.norm(t, axis=1, keepdims=True), 1e-12)
    ang = np.linspace(0.0, 2 * np.pi, OFFSET_ANGLES, endpoint=False)
    dirs = np.stack([np.cos(ang), np.sin(ang)], axis=1)
    offsets = np.concatenate([[[0.0, 0.0]], (np.asarray(OFFSET_RADII)[:, None, None] * dirs[None]).reshape(-1, 2)])
    u = np.cross(t, _least_aligned(t))
    u /= np.maximum(np.linalg.norm(u, axis=1, keepdims=True), 1e-12)
    v = np.cross(t, u)
    O = offsets[None, :, :1] * u[:, None, :] + offsets[None, :, 1:] * v[:, None, :]     # (K-2, C, 3)
    O[..., ~free_axes] = 0.0
    O -= np.einsum("kci,ki->kc", O, t)[..., None] * t[:, None, :]    # stay across the corridor
    cand = P[1:-1, None, :] + O
    c = _clearance(cand.reshape(-1, 3), checker, low, high, free_axes).reshape(cand.shape[:2])
    score = np.minimum(c, CLEARANCE_CAP) - 1e-3 * np.linalg.norm(O, axis=2)
    best = cand[np.arange(K - 2), np.argmax(score, axis=1)]
    out = P.copy()
    out[1:-1] = best
    for _ in range(K):   # undo moves next to a colliding segment until the polyline is free
        bad = ~checker.segments_free(out[:-1], out[1:])
        if not bad.any():
            return out
        idx = np.unique(np.r_[np.flatnonzero(bad), np.flatnonzero(bad) + 1])
        out[idx] = P[idx]
    return P.copy()


def _least_aligned(t: np.ndarray) -> np.ndarray:
    """(K, 3) per row the unit axis least aligned with the row of ``t`` (a cross-product partner)."""
    e = np.zeros_like(t)
    e[np.arange(t.shape[0]), np.argmin(np.abs(t), axis=1)] = 1.0
    return e


def seed_tree(planner, guide: Guide) -> int:
    """Chain rest-to-rest LQR steers from the root through the guide's waypoints (the last one the
    goal state itself); every edge reached, inside the input limits, collision-free, and collision-free
    when flown on the nonlinear model from where the flight of the chain so far ends (so the chain's
    solution passes the solution flight check). Each step goes to the farthest of the next JUMPS
    waypoints it can (fewer, longer edges where the corridor is open), turning at most
    ``max_attitude_step``; when not even the next one works, the step is retried towards its midpoint
    (halved at most MAX_HALVINGS times), at most MAX_HALVINGS partial steps per waypoint; the chain
    stops where that fails. Returns the number of nodes added."""
    sp, nodes = planner.space, planner.nodes
    targets = _waypoint_states(planner, guide)
    i, k, partial, added = 0, 0, 0, 0
    flown = nodes.X[0].copy()
    while k < len(targets):
        (j, flown_j), k_next = _farthest_step(planner, i, flown, targets, k)
        target, tries = targets[k], 0
        while j < 0 and tries < MAX_HALVINGS:
            target = 0.5 * (nodes.X[i] + target)
            target[sp.rate_indices] = 0.0
            tries += 1
            j, flown_j = _chain_step(planner, i, flown, target)
        if j < 0:
            break
        i, flown, added = j, flown_j, added + 1
        if tries == 0:
            k, partial = k_next, 0
        else:
            partial += 1
            if partial > MAX_HALVINGS:
                break
    if not nodes.at_goal[i] and planner.connect_goal:
        planner.connect_to_goal(i)
    return added


def _farthest_step(planner, i: int, flown, targets: list, k: int):
    """((new node, flown end state), next waypoint index) of the farthest feasible step from node i
    among waypoints k + JUMPS - 1, ..., k + 1, k; ((-1, None), k) when none works."""
    sp = planner.space
    att = sp.attitude_indices
    for jump in JUMPS:
        m = min(k + jump, len(targets)) - 1
        if m < k or (jump > 1 and m == k):
            continue
        t = targets[m]
        if jump > 1 and planner.max_attitude_step is not None and att.size and \
                np.max(np.abs(t[att] - planner.nodes.X[i][att])) > planner.max_attitude_step:
            continue
        step = _chain_step(planner, i, flown, t)
        if step[0] >= 0:
            return step, m + 1
    return (-1, None), k


def _waypoint_states(planner, guide: Guide) -> list[np.ndarray]:
    """Rest states at the waypoints after the start (attitude interpolated by progress); the last
    is the goal state."""
    sp = planner.space
    out = []
    for p, s in zip(guide.points[1:-1], guide.progress[1:-1]):
        x = planner._goal_x.copy()
        x[guide.position] = p[: guide.position.size]
        if guide.a0 is not None:
            x[guide.attitude] = guide.attitude_at(float(s))
        x[sp.rate_indices] = 0.0
        out.append(x)
    out.append(planner._goal_x.copy())
    return out


def _flight_end(planner, x_flown, target, steps: int, t0: float):
    """With linear steering and ``verify_nonlinear``: the end of the edge flown on the nonlinear
    model (its own controller, the same steps) from ``x_flown`` starting at time ``t0``, or None
    when that flight collides (at its times, among moving keep-outs) or diverges; ``x_flown``
    itself when nothing is flown."""
    if not planner.verify_nonlinear or planner.space.steer_model != "linear":
        return x_flown
    flown, _ = planner.space.track_nonlinear(x_flown, target[None], [steps])
    if flown.shape[0] != steps + 1 or not planner.collision_free(flown[None], t0)[0]:
        return None
    return flown[-1]


def _chain_step(planner, i: int, x_flown, target: np.ndarray):
    """(node, flown end) of node ``target`` added under node i through a feasible LQR steer that is
    collision-free, also flown on the nonlinear model from ``x_flown`` (:func:`_flight_end`);
    (-1, None) if there is none."""
    sp, nodes = planner.space, planner.nodes
    try:
        loc = sp.local(target)
    except OmplLqrError:
        return -1, None
    out = sp.steer_many(nodes.X[i][None], target[None], loc, sp.connect_budget)
    if not out.feasible()[0]:
        return -1, None
    xs, us = out.trajectory(0)
    t0 = nodes.time(i)                       # the edge leaves node i when the robot arrives there
    if not planner.collision_free(xs[None], t0)[0]:
        return -1, None
    end = _flight_end(planner, x_flown, target, xs.shape[0] - 1, t0)
    if end is None:
        return -1, None
    j = nodes.add(target.copy(), i, nodes.cost[i] + float(out.cost[0]), loc, (xs.copy(), us.copy()))
    planner._check_goal(j)
    return j, end
