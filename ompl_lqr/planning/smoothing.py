"""Trajectory smoothing by shortcutting (the paper's section of that name, after Geraerts & Overmars).

Two shortcutters over the same dense validity check (:class:`PolylineCheck`):

* :func:`ompl_shortcut`: OMPL's ``og.PathSimplifier`` on the planner's path: ``partialShortcutPath``
  (random pairs of points on the path, straight-line interpolation, keep if valid and shorter),
  ``ropeShortcutPath``, ``reduceVertices`` or all of them (``simplifyMax``). The shortcuts are
  checked by the SpaceInformation's own validity checker / motion validator; the result is then
  re-checked densely and discarded (the input is returned) if it fails.
* :func:`lqr_shortcut`: the paper's variant in which the "straight-line interpolation" is an LQR
  steer on the model: pick vertices a < b, run the LQR closed loop from x_a toward x_b (a
  :class:`~ompl_lqr.control.setpoint.SetpointTracker`), and splice it in when it reaches x_b
  within a tolerance, is collision-free (every rollout state and the stored polyline, densely) and
  makes the path cheaper. Every accepted shortcut is therefore a closed-loop trajectory of the model.

Paths are numpy arrays (M, d) of planned states. Cost defaults to the arc length over the chosen
``channels`` (additive, so a segment and its sub-segments are compared fairly); any
``cost(path) -> float`` may be given instead. :class:`SmoothingResult` reports the gain. The
densifying and the point / exact segment tests are ``ompl_lqr/scene/clearance.py``'s.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Callable, Sequence

import numpy as np

from ..control.setpoint import SetpointTracker, hover_setpoint
from ..errors import InputError
from ..scene.clearance import (densify_polyline, ellipsoids_of, points_free, sampling_step, segments_clear,
                               snapshot_time)
from ..validation import as_array

Array = np.ndarray


# ---------------------------------------------------------------------------- measures and checks
def path_length(path: Array, channels: Sequence[int] | None = None) -> float:
    """Euclidean arc length of the polyline over ``channels`` (all by default)."""
    P = np.asarray(path, float)
    if channels is not None:
        P = P[:, np.asarray(channels, int)]
    return float(np.linalg.norm(np.diff(P, axis=0), axis=1).sum()) if len(P) > 1 else 0.0


def segment_test(keepouts, position: Sequence[int] = (0, 1, 2), margin: float = 0.0) -> Callable[[Array], bool]:
    """``free(path) -> bool``: every straight segment of the path's positions ``x[position]`` clears
    the ellipsoids of ``keepouts`` grown by ``margin`` [m], tested in closed form (planar paths,
    with fewer than 3 position channels, are not tested this way)."""
    pos = np.asarray(position, int)
    ellipsoids = ellipsoids_of(keepouts, margin)

    def free(P: Array) -> bool:
        if not len(ellipsoids) or pos.size != 3:
            return True
        return bool(np.all(segments_clear(ellipsoids, P[:-1, pos], P[1:, pos])))

    return free


class PolylineCheck:
    """``check(path) -> bool``: every state of the path interpolated at ``resolution`` is valid
    (and, if ``segments_free`` is given, that exact test of the straight segments holds too).

    ``states_valid(X (K, d)) -> bool array`` is the vectorised validity of states; build it from
    keep-outs (:meth:`from_keepouts`: ellipsoid segments tested in closed form, so even a graze
    thinner than the sampling step is caught) or from any per-state checker
    (:meth:`from_state_checker`, e.g. the planner's own StateValidityChecker), so both shortcutters
    see the same validity.
    """

    def __init__(self, states_valid: Callable[[Array], Array], resolution: float,
                 channels: Sequence[int] | None = None,
                 segments_free: Callable[[Array], bool] | None = None):
        if not (np.isfinite(resolution) and resolution > 0):
            raise InputError("resolution", resolution, "must be a positive distance")
        self.states_valid, self.resolution, self.channels = states_valid, float(resolution), channels
        self.segments_free = segments_free
        self.calls = 0

    def dense(self, path: Array) -> Array:
        return densify_polyline(path, self.resolution, channels=self.channels)

    def __call__(self, path: Array) -> bool:
        self.calls += 1
        path = np.asarray(path, float)
        if self.segments_free is not None and len(path) > 1 and not self.segments_free(path):
            return False
        return bool(np.all(self.states_valid(self.dense(path))))

    @classmethod
    def from_keepouts(cls, keepouts, *, position: Sequence[int] = (0, 1, 2), resolution: float | None = None,
                      lower=None, upper=None) -> "PolylineCheck":
        """Positions ``x[position]`` outside every keep-out (and the states inside the box
        [lower, upper], if given); resolution defaults to a quarter of the smallest semi-axis."""
        pos = np.asarray(position, int)
        res = resolution if resolution is not None else sampling_step(keepouts)
        t = snapshot_time(keepouts)

        def valid(X):
            ok = points_free(keepouts, X[:, pos], t)
            if lower is not None:
                ok &= np.all(X >= np.asarray(lower) - 1e-12, axis=1)
            if upper is not None:
                ok &= np.all(X <= np.asarray(upper) + 1e-12, axis=1)
            return ok

        return cls(valid, res, channels=pos, segments_free=segment_test(keepouts, pos))

    @classmethod
    def from_state_checker(cls, is_valid: Callable[[Array], bool], resolution: float,
                           channels: Sequence[int] | None = None) -> "PolylineCheck":
        return cls(lambda X: np.fromiter((bool(is_valid(x)) for x in X), bool, len(X)), resolution, channels)


@dataclass
class SmoothingResult:
    path: Array
    method: str
    length_before: float
    length_after: float
    cost_before: float
    cost_after: float
    attempts: int
    accepted: int
    seconds: float
    valid: bool = True
    shortcuts: list = field(default_factory=list)   # lqr_shortcut: the spliced state sequences

    @property
    def length_gain(self) -> float:
        """Fraction of the length removed: 1 - after / before."""
        return 1.0 - self.length_after / self.length_before if self.length_before > 0 else 0.0

    @property
    def cost_gain(self) -> float:
        return 1.0 - self.cost_after / self.cost_before if self.cost_before > 0 else 0.0

    def summary(self) -> dict:
        return {"method": self.method, "states_after": int(len(self.path)),
                "length_before": self.length_before, "length_after": self.length_after,
                "length_gain": self.length_gain, "cost_before": self.cost_before,
                "cost_after": self.cost_after, "cost_gain": self.cost_gain, "attempts": self.attempts,
                "accepted": self.accepted, "seconds": self.seconds, "valid": self.valid}


def _seeded_input(path, rng) -> Array:
    """The path as an (M, d) array, after checking that the shortcutter got a numpy Generator."""
    if not isinstance(rng, np.random.Generator):
        raise InputError("rng", rng, "pass a numpy Generator (np.random.default_rng(seed))")
    return as_array(path, "path", (None, None))


def _cost_fn(cost, channels):
    return cost if cost is not None else (lambda P: path_length(P, channels))


# ---------------------------------------------------------------------------- OMPL's PathSimplifier
OMPL_METHODS = {
    "partial": "partialShortcutPath",
    "rope": "ropeShortcutPath",
    "reduce": "reduceVertices",
    "max": "simplifyMax",
}


def to_ompl_path(si, path: Array):
    """A PathGeometric holding copies of the rows of ``path``."""
    from ompl import geometric as og

    states = []
    for row in np.asarray(path, float):
        s = si.allocState()
        for i, v in enumerate(row):
            s[i] = float(v)
        states.append(s)
    return og.PathGeometric(si, states)  # copies; the allocated states are freed with their wrappers


def from_ompl_path(p, dim: int) -> Array:
    return np.array([[p.getState(k)[i] for i in range(dim)] for k in range(p.getStateCount())], float)


def ompl_shortcut(si, path: Array, *, goal=None, method: str = "max", check: PolylineCheck | None = None,
                  cost: Callable[[Array], float] | None = None, channels: Sequence[int] | None = None,
                  rounds: int = 40) -> SmoothingResult:
    """Shortcut ``path`` with ``og.PathSimplifier(si, goal)`` (module doc); ``method`` in OMPL_METHODS.

    With a ``check``, a result that fails it is not returned: the method is re-run in ``rounds``
    small guarded steps (a few shortcuts each, every step kept only if the whole path passes), so a
    checker that samples too coarsely (a graze between its samples) cannot leak into the output.
    """
    from ompl import geometric as og

    if method not in OMPL_METHODS:
        raise InputError("method", method, f"must be one of {sorted(OMPL_METHODS)}")
    path = as_array(path, "path", (None, None))
    cost_of = _cost_fn(cost, channels)
    t0 = time.perf_counter()
    ps = og.PathSimplifier(si, goal) if goal is not None else og.PathSimplifier(si)
    dim = path.shape[1]
    p = to_ompl_path(si, path)
    getattr(ps, OMPL_METHODS[method])(p)
    out, attempts, accepted = from_ompl_path(p, dim), 1, 1
    if check is not None and not check(out):
        out, accepted = path.copy(), 0
        for attempts in range(1, int(rounds) + 1):
            p = to_ompl_path(si, out)
            _guarded_step(ps, p, method)
            trial = from_ompl_path(p, dim)
            if check(trial) and cost_of(trial) <= cost_of(out):
                out, accepted = trial, accepted + 1
    return SmoothingResult(out, f"ompl_{method}", path_length(path, channels), path_length(out, channels),
                           cost_of(path), cost_of(out), attempts, accepted, time.perf_counter() - t0,
                           check is None or bool(check(out)))


def _guarded_step(ps, p, method: str) -> None:
    """A few shortcuts of ``method`` (one guarded round of :func:`ompl_shortcut`)."""
    if method in ("partial", "max"):
        ps.partialShortcutPath(p, 3, 3)
    elif method == "reduce":
        ps.reduceVertices(p, 3, 3)
    else:
        ps.ropeShortcutPath(p)


# ---------------------------------------------------------------------------- seeded straight-line shortcuts
def _point_at(P: Array, cum: Array, s: float) -> tuple[int, Array]:
    """(segment index i, the point at arc length s on segment P[i] -> P[i+1])."""
    i = int(np.clip(np.searchsorted(cum, s, side="right") - 1, 0, len(P) - 2))
    L = cum[i + 1] - cum[i]
    w = (s - cum[i]) / L if L > 0 else 0.0
    return i, P[i] + w * (P[i + 1] - P[i])


def random_shortcut(path: Array, check: PolylineCheck, *, rng: np.random.Generator, iterations: int = 300,
                    channels: Sequence[int] | None = None, cost: Callable[[Array], float] | None = None,
                    max_seconds: float | None = None) -> SmoothingResult:
    """Geraerts & Overmars' partial shortcuts with a numpy ``rng`` (reproducible, unlike OMPL's
    PathSimplifier, whose RNG state depends on everything the process did before): two random
    points along the path (by arc length over ``channels``), joined by a straight segment when that
    segment passes ``check`` and the path gets cheaper; then a greedy pass drops every vertex whose
    neighbours can be joined. Only the new segment is checked (the rest of the path is unchanged)."""
    path = _seeded_input(path, rng)
    cost_of = _cost_fn(cost, channels)
    idx = slice(None) if channels is None else np.asarray(channels, int)
    t0 = time.perf_counter()
    P = path.copy()
    attempts = accepted = 0
    for _ in range(int(iterations)):
        if len(P) < 3 or (max_seconds is not None and time.perf_counter() - t0 > max_seconds):
            break
        cum = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(P[:, idx], axis=0), axis=1))]
        if cum[-1] <= 0:
            break
        s1, s2 = np.sort(rng.uniform(0.0, cum[-1], 2))
        i1, a = _point_at(P, cum, s1)
        i2, b = _point_at(P, cum, s2)
        if i1 == i2:
            continue                       # one straight segment already
        attempts += 1
        old = np.vstack([a, P[i1 + 1:i2 + 1], b])
        if cost_of(np.vstack([a, b])) >= cost_of(old) - 1e-12 or not check(np.vstack([a, b])):
            continue
        P = np.vstack([P[:i1 + 1], a, b, P[i2 + 1:]])
        accepted += 1
    k = 1
    while k < len(P) - 1:                  # greedy vertex reduction (deterministic)
        if check(P[[k - 1, k + 1]]) and cost_of(P[[k - 1, k + 1]]) <= cost_of(P[k - 1:k + 2]) + 1e-12:
            P = np.delete(P, k, axis=0)
        else:
            k += 1
    return SmoothingResult(P, "shortcut", path_length(path, channels), path_length(P, channels),
                           cost_of(path), cost_of(P), attempts, accepted, time.perf_counter() - t0,
                           bool(check(P)))


# ---------------------------------------------------------------------------- LQR shortcutting
Steer = Callable[[Array, Array], "tuple[Array, bool]"]


def tracker_steer(tracker: SetpointTracker, *, tol: float = 0.02, max_steps: int = 600,
                  channels: Sequence[int] | None = None, embed: Callable[[Array], Array] | None = None,
                  project: Callable[[Array], Array] | None = None) -> Steer:
    """A steer function for :func:`lqr_shortcut`: the LQR closed loop of ``tracker`` from x_a toward
    the hover set-point of x_b. ``embed``/``project`` map planned states to the tracker's (e.g. the
    12 base states into the 16-state robot with the arm held) and back; ``channels`` are in the
    tracker's state and decide when x_b is reached."""
    embed = embed or (lambda s: np.asarray(s, float))
    project = project or (lambda X: X)

    def steer(xa: Array, xb: Array) -> tuple[Array, bool]:
        target = hover_setpoint(embed(xb), channels)
        xs, _, reached = tracker.steer(embed(xa), target, tol=tol, max_steps=max_steps, channels=channels)
        return project(xs), reached

    return steer


def _thin(states: Array, spacing: float, channels) -> Array:
    """Keep the first, the last and every state at least ``spacing`` (over channels) from the last kept."""
    sub = states if channels is None else states[:, np.asarray(channels, int)]
    keep = [0]
    for k in range(1, len(states) - 1):
        if np.linalg.norm(sub[k] - sub[keep[-1]]) >= spacing:
            keep.append(k)
    keep.append(len(states) - 1)
    return states[keep]


def lqr_shortcut(path: Array, steer: Steer, check: PolylineCheck, *, rng: np.random.Generator,
                 iterations: int = 100, cost: Callable[[Array], float] | None = None,
                 channels: Sequence[int] | None = None, spacing: float = 0.05,
                 max_seconds: float | None = None) -> SmoothingResult:
    """Random LQR shortcuts (module doc). ``spacing`` thins the stored rollout states (the dense
    rollout itself is checked too); ``max_seconds`` bounds the wall time."""
    path = _seeded_input(path, rng)
    cost_of = _cost_fn(cost, channels)
    t0 = time.perf_counter()
    P = path.copy()
    attempts = accepted = 0
    spliced = []
    for _ in range(int(iterations)):
        if len(P) < 3 or (max_seconds is not None and time.perf_counter() - t0 > max_seconds):
            break
        a, b = np.sort(rng.choice(len(P), size=2, replace=False))
        if b - a < 2:
            continue
        attempts += 1
        rollout, reached = steer(P[a], P[b])
        if not reached:
            continue
        # the rollout ends within tol of x_b; a last short edge joins it to the stored vertex
        new = np.vstack([_thin(rollout, spacing, channels), P[b:b + 1]])
        if cost_of(new) >= cost_of(P[a:b + 1]) - 1e-12:
            continue
        if not (check(np.vstack([rollout, P[b:b + 1]])) and check(new)):
            continue
        P = np.vstack([P[:a], new, P[b + 1:]])
        spliced.append(new)
        accepted += 1
    return SmoothingResult(P, "lqr_shortcut", path_length(path, channels), path_length(P, channels),
                           cost_of(path), cost_of(P), attempts, accepted, time.perf_counter() - t0,
                           bool(check(P)), spliced)
