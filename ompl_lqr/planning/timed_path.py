"""Timed shortcuts: a fast flown trajectory that keeps a time-aware plan valid at its times.

LQR-RRT* steers to rest targets, so its own timed trajectory stops at every node (following it cost
46.9 against 19.7 for the shortcut + re-timed path on printer_to_site). Among moving keep-outs the
time-free shortcut + re-timing throws the plan's timing away: the re-timed flight arrives wherever it
arrives, and may meet the keep-out the plan avoided. :func:`timed_shortcut` shortcuts the plan *in
space and time*: a timed path is planned states on a uniform grid t0 + k dt (the planner's own
trajectory to begin with, free at its times); a shortcut replaces the rows i..j by a straight piece
flown with a speed profile (:func:`straight_piece`: ramps of ``accel`` from the speeds along the
piece at its ends to ``speed``, attitude likewise), and every later row moves by the time saved. It is
kept when

* the new piece clears the static keep-outs by ``margin`` (sampled and exact segment test) and the
  moving ones grown by ``moving_margin`` at its times (closed form, :mod:`.timing`'s rule),
* every later row still clears the grown moving keep-outs at its shifted time, and the robot can
  still hold at the goal from its new arrival time on,
* the timed path's cost sum_k dt 1/2 (x_k - x_goal)' Q (x_k - x_goal) goes down (the state part of
  the re-timed LQR cost: less time far from the goal).

A piece that would meet a moving keep-out is retried with a wait at its end (``waits``: the robot
flies the piece at full speed, then holds still there until a keep-out has passed; the cheapest
wait that is free is kept). The result is a reference for :func:`~.retiming.track_reference`;
post-processing flies it and checks the flight at its times (docs/planning.md, post-processing rule).
Configuration channels are the first half of the planned state and their rates the second half (the
base's position, attitude / velocity, Euler rates), positions at the checker's position indices.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import InputError
from ..scene.clearance import ellipsoids_of
from ..scene.moving import hold_values, moving_segment_values
from ..trajectory import Trajectory
from .smoothing import PolylineCheck, segment_test
from .timing import TimedChecker, split_moving

Array = np.ndarray


@dataclass(frozen=True)
class TimedOptions:
    """Speeds of the straight pieces and the shortcut search (module doc)."""

    speed: float = 0.18           # m/s cruise (the scenes' velocity bound is 0.2 m/s per axis)
    accel: float = 0.05           # m/s^2 ramps (1.5 N on the ~10 kg base: 0.15 m/s^2 available)
    rate: float = 0.15            # rad/s attitude cruise
    angular_accel: float = 0.05   # rad/s^2
    iterations: int = 200
    margin: float = 0.05          # m: new pieces clear the static keep-outs by this
    moving_margin: float = 0.10   # m: new or shifted rows clear the moving keep-outs by this (tracking lag)
    waits: tuple[float, ...] = (0.0, 0.6, 1.2, 2.4, 4.0, 6.0, 9.0, 13.0, 18.0, 25.0, 35.0)   # s held at a piece's end


@dataclass
class TimedPath:
    """Planned states (n, d) at the times t0 + k dt."""

    states: Array
    t0: float
    dt: float

    @property
    def times(self) -> Array:
        return self.t0 + self.dt * np.arange(len(self.states))

    def reference(self, space) -> Trajectory:
        """The timed path as a full-state reference (kind "timed"; no feed-forward inputs)."""
        n = len(self.states)
        return Trajectory(self.times, space.embed(self.states), np.zeros((n, space.full_nu)),
                          {"kind": "timed", "dt": self.dt})


def progress_profile(rate_a: float, rate_b: float, rate_max: float, accel: float, dt: float) -> tuple[Array, Array]:
    """(sigma, sigma_dot) on the grid k dt of a progress sigma from 0 to 1 that starts at rate
    ``rate_a``, cruises at most at ``rate_max`` with ramps of ``accel`` and ends at ``rate_b``
    (trapezoid, or triangle when too short), stretched to end exactly on the grid."""
    if not (rate_max > 0 and accel > 0 and dt > 0):
        raise InputError("rate_max", rate_max, "rates, acceleration and step must be positive")
    a, b = min(max(rate_a, 0.0), rate_max), min(max(rate_b, 0.0), rate_max)
    b = min(b, math.sqrt(a * a + 2.0 * accel))            # an end rate reachable within the piece
    a = min(a, math.sqrt(b * b + 2.0 * accel))
    peak = rate_max
    if (2 * peak * peak - a * a - b * b) / (2.0 * accel) > 1.0:
        peak = math.sqrt(accel + 0.5 * (a * a + b * b))
    t1, t3 = (peak - a) / accel, (peak - b) / accel
    d1, d3 = 0.5 * (peak + a) * t1, 0.5 * (peak + b) * t3
    t2 = max(0.0, (1.0 - d1 - d3) / peak)
    T = t1 + t2 + t3
    k = max(1, int(math.ceil(T / dt - 1e-9)))
    lam = T / (k * dt)                                     # <= 1: a little slower, ends on the grid
    tau = lam * dt * np.arange(k + 1)
    s = np.where(tau < t1, a * tau + 0.5 * accel * tau**2,
                 np.where(tau < t1 + t2, d1 + peak * (tau - t1),
                          1.0 - b * (T - tau) - 0.5 * accel * (T - tau) ** 2))
    v = np.where(tau < t1, a + accel * tau, np.where(tau < t1 + t2, peak, b + accel * (T - tau)))
    s[0], s[-1] = 0.0, 1.0
    return np.clip(s, 0.0, 1.0), lam * v


def straight_piece(xa: Array, xb: Array, position: Array, dt: float, options: TimedOptions) -> Array:
    """Planned states (k+1, d) flying straight from ``xa`` to ``xb`` (configuration halves) on the
    grid dt at the cruise speeds, entering and leaving with xa's / xb's speed along the piece."""
    nc = xa.size // 2
    delta = xb[:nc] - xa[:nc]
    pos = np.asarray(position, int)
    other = np.setdiff1d(np.arange(nc), pos)
    L = float(np.linalg.norm(delta[pos]))
    turn = float(np.max(np.abs(delta[other]))) if other.size else 0.0
    caps = [(L / options.speed, L / options.accel), (turn / options.rate, turn / options.angular_accel)]
    caps = [c for c in caps if c[0] > 0]
    if not caps:
        return np.stack([xa, xb])
    # progress rate and acceleration limits: the most demanding of position and attitude
    rate_max = min(1.0 / c[0] for c in caps)
    accel = min(1.0 / c[1] for c in caps)
    along = lambda x: float(x[nc:][pos] @ delta[pos]) / (L * L) if L > 0 else 0.0
    s, sd = progress_profile(along(xa), along(xb), rate_max, accel, dt)
    out = np.empty((s.size, xa.size))
    out[:, :nc] = xa[:nc] + s[:, None] * delta
    out[:, nc:] = sd[:, None] * delta
    return out


class TimedCheck:
    """The validity of a timed path's new and shifted rows (module doc): the static part with the
    problem checker's rule plus ``margin`` (exact segments), the moving ellipsoids grown by
    ``moving_margin`` in closed form at the rows' times, and the hold at the goal."""

    def __init__(self, checker, dt: float, margin: float, moving_margin: float):
        self.dt = float(dt)
        timed = TimedChecker.for_checker(checker, dt)
        static = checker if timed is None else timed.static
        pos = checker.position_indices
        self.positions = checker.positions
        self.static = PolylineCheck(static.states_free, static.resolution, channels=pos,
                                    segments_free=segment_test(static.keepouts, pos, margin))
        moving = split_moving(checker.keepouts)[1] if timed is not None else None
        self.moving = ellipsoids_of(moving, moving_margin) if moving is not None and len(moving) else None

    def moving_free(self, X: Array, t0: float) -> bool:
        if self.moving is None or len(X) < 2:
            return True
        P = self.positions(X)
        ta = t0 + self.dt * np.arange(len(P) - 1)
        return bool(np.all(moving_segment_values(self.moving, P[:-1], P[1:], ta, ta + self.dt) >= 0.0))

    def holds(self, x: Array, t: float) -> bool:
        return self.moving is None or bool(hold_values(self.moving, self.positions(x[None]), t)[0] >= 0.0)


def with_wait(piece: Array, steps: int, end: Array) -> Array:
    """``piece`` followed by ``steps`` rows at rest at its end (configuration of ``end``)."""
    if steps <= 0:
        return piece
    rest = piece[-1].copy()
    rest[rest.size // 2:] = 0.0
    piece = piece.copy()
    piece[-1] = rest
    return np.vstack([piece, np.repeat(rest[None], steps, axis=0)])


def path_cost(X: Array, goal: Array, Q: Array, dt: float) -> float:
    """sum_k dt 1/2 (x_k - goal)' Q (x_k - goal) over the rows but the last (held at the goal)."""
    e = X[:-1] - goal
    return float(dt * 0.5 * np.einsum("ki,ij,kj->", e, Q, e))


def timed_shortcut(path: TimedPath, check: TimedCheck, goal: Array, Q: Array, position, *,
                   rng: np.random.Generator, options: TimedOptions = TimedOptions()) -> tuple[TimedPath, int]:
    """(the shortcut timed path, how many shortcuts were kept) (module doc). The first try is the
    whole path in one straight piece, then ``options.iterations`` random pairs of rows."""
    X, dt = path.states.copy(), path.dt
    cost = path_cost(X, goal, Q, dt)
    accepted = 0
    for it in range(options.iterations + 1):
        n = len(X)
        if n < 3:
            break
        if it == 0:
            i, j = 0, n - 1
        else:
            i, j = sorted(rng.choice(n, size=2, replace=False))
            if j - i < 2:
                continue
        fly = straight_piece(X[i], X[j], position, dt, options)
        fly[0] = X[i]                                                # the row it leaves from stays
        if not check.static(fly):
            continue                                                 # static: no timing helps
        for wait in options.waits:
            piece = with_wait(fly, int(round(wait / dt)), X[j])
            rest = X[j + 1:]
            cand = np.vstack([X[:i], piece, rest])
            new_cost = path_cost(cand, goal, Q, dt)
            if new_cost >= cost - 1e-12:
                break                                                # a longer wait only costs more
            t_i = path.t0 + dt * i
            shift = (i + len(piece) - 1) != j                       # the rows after it move in time
            if shift:
                free = check.moving_free(np.vstack([piece, rest]), t_i) and \
                    check.holds(cand[-1], path.t0 + dt * (len(cand) - 1))
            else:
                free = check.moving_free(piece, t_i)
            if free:
                X, cost = cand, new_cost
                accepted += 1
                break
    return TimedPath(X, path.t0, dt), accepted
