"""Compiled (numba) kernels of LQR-RRT*'s per-iteration hot path.

One iteration made a few hundred small numpy calls (docs/planning.md "Performance"): their fixed
cost per call, not the arithmetic, bounded the iteration time. These loops fuse them: the LQR
metric to every node (the per-entry X'SX rows extended and V written in one pass) and to a few
candidates, the rewire's branch guard, every linear steer of a batch in one call (reach step,
cost and input-limit test by the closed-loop recursion on the stacked entries of
:class:`.local_lqr.ClosedLoops`, stopping at the reach step), a steer's trajectory, an edge's
cost, and the trajectory check against static ellipsoids and boxes.

Each kernel computes what the numpy code it replaces computes; sums run in another order (and
may be reassociated: ``FASTMATH``), so values agree to rounding. ``ENABLED`` switches them off
(``OMPL_LQR_NO_JIT=1``): the numpy path then runs, the reference tests/test_kernels.py compares
the kernels and whole planner trees against. ``cache=True`` keeps the compiled code beside the
module (``__pycache__``), so only a machine's first run compiles.
"""
from __future__ import annotations

import os

import numpy as np

try:
    from numba import njit
except ImportError:   # the numpy path runs (numba is a dependency; this keeps a broken install usable)
    njit = None

ENABLED = njit is not None and os.environ.get("OMPL_LQR_NO_JIT", "") in ("", "0")


# sums may be reassociated (vectorised, several partial sums): rounding-level differences only;
# NaN and infinity keep their IEEE meaning (no "nnan"/"ninf": an input-limit test must see NaN)
FASTMATH = {"reassoc", "contract"}


def _jit(f):
    return njit(cache=True, nogil=True, fastmath=FASTMATH)(f) if njit is not None else f


@_jit
def metric_rows(X, S, q, done, n, x, out):
    """V (out[:n]) = 1/2 X'SX - X (S x) + 1/2 x'(S x) for the nodes X[:n], one entry's S; q holds
    that entry's X'SX per node, filled for rows < done: rows done..n are filled first."""
    d = X.shape[1]
    for r in range(done, n):
        acc = 0.0
        for i in range(d):
            s = 0.0
            for j in range(d):
                s += X[r, j] * S[j, i]
            acc += s * X[r, i]
        q[r] = acc
    b = np.empty(d)
    for i in range(d):
        s = 0.0
        for j in range(d):
            s += S[i, j] * x[j]
        b[i] = s
    c = 0.0
    for i in range(d):
        c += x[i] * b[i]
    c *= 0.5
    for r in range(n):
        s = 0.0
        for i in range(d):
            s += X[r, i] * b[i]
        out[r] = (0.5 * q[r] - s) + c


@_jit
def _drift(T, r, x_op, drift, g):
    """g = (T[r] - x_op) @ drift into g; True when any g is nonzero (or NaN)."""
    d = g.shape[0]
    moving = False
    for i in range(d):
        s = 0.0
        for j in range(d):
            s += (T[r, j] - x_op[j]) * drift[j, i]
        g[i] = s
        moving = moving or s != 0.0
    return moving


@_jit
def _two_forms(S, Q, dx):
    """(dx' S dx, dx' Q dx) in one pass over dx."""
    d = dx.shape[0]
    v = 0.0
    w = 0.0
    for i in range(d):
        t = 0.0
        u = 0.0
        for j in range(d):
            t += S[i, j] * dx[j]
            u += Q[i, j] * dx[j]
        v += dx[i] * t
        w += dx[i] * u
    return v, w


@_jit
def _inputs_ok(K, dx, low, high):
    """Every input of u = K dx inside [low, high] (NaN: outside)."""
    for a in range(K.shape[0]):
        u = 0.0
        for j in range(dx.shape[0]):
            u += K[a, j] * dx[j]
        if not (u <= high[a] and u >= low[a]):
            return False
    return True


@_jit
def steer_batch(Acl, S, stage, K, x_op, drift, ids, D, T, tol, N, low, high, steps, reached, cost, G, within):
    """m linear closed-loop steers (:mod:`.linear_steer`), row r on entry e = ids[r] of the stacked
    closed loops (:class:`.local_lqr.ClosedLoops`): dx_0 = D[r], g = G[r] = (T[r] - x_op[e]) @
    drift[e], dx_{k+1} = Acl[e] dx_k + g. steps = the first k <= N with dx_k'S dx_k <= tol
    max(dx_0'S dx_0, 2e-12) (else N, not reached); cost = 1/2 sum_{k < steps} dx_k' stage[e] dx_k
    (stage = Q + K'RK); within = every input K[e] dx_k (k < steps) inside [low, high]. The packed
    forms' values by the recursion they were built from: a few d x d matrices in cache instead
    of (N+1, p) forms streamed per row."""
    m, d = D.shape
    dx = np.empty(d)
    nxt = np.empty(d)
    for r in range(m):
        e = ids[r]
        moving = _drift(T, r, x_op[e], drift[e], G[r])
        A, Se, Qe, Ke = Acl[e], S[e], stage[e], K[e]
        for i in range(d):
            dx[i] = D[r, i]
        v0, stage_k = _two_forms(Se, Qe, dx)
        thr = tol * max(v0, 2e-12)
        n = N
        hit = v0 <= thr
        bad = N
        c = 0.0
        if hit:
            n = 0
        else:
            for k in range(N):
                c += stage_k
                if bad == N and not _inputs_ok(Ke, dx, low, high):
                    bad = k
                for i in range(d):
                    t = 0.0
                    for j in range(d):
                        t += A[i, j] * dx[j]
                    nxt[i] = t + G[r, i] if moving else t
                for i in range(d):
                    dx[i] = nxt[i]
                v, stage_k = _two_forms(Se, Qe, dx)     # the reach test now, the stage cost next step
                if v <= thr:
                    n = k + 1
                    hit = True
                    break
        steps[r], reached[r], cost[r], within[r] = n, hit, 0.5 * c, bad >= n


@_jit
def _point_free(p0, p1, p2, L, cL, R, cR, halves, r2):
    """The static point test (:class:`.point_test.StaticPointTest`): outside every ellipsoid
    (|p L_e - c_e L_e|^2 >= 1) and farther than the radius from every box."""
    for e in range(cL.shape[0] // 3):
        s = 0.0
        for c in range(3):
            y = (p0 * L[0, 3 * e + c] + p1 * L[1, 3 * e + c] + p2 * L[2, 3 * e + c]) - cL[3 * e + c]
            s += y * y
        if not s >= 1.0:
            return False
    for b in range(halves.shape[0]):
        s = 0.0
        for c in range(3):
            y = abs((p0 * R[0, 3 * b + c] + p1 * R[1, 3 * b + c] + p2 * R[2, 3 * b + c]) - cR[3 * b + c]) - halves[b, c]
            y = max(y, 0.0)
            s += y * y
        if not s > r2:
            return False
    return True


@_jit
def first_collision(X, pos, pad, low, high, open_box, L, cL, R, cR, halves, r2, resolution, out):
    """:meth:`.validity.PositionChecker.first_collision` of trajectories X (m, N+1, d) against
    static keep-outs: out[i] = the first colliding segment of trajectory i, N if none, -1 for a
    colliding start. Every state is tested (inside the workspace box, then the point test);
    segments with both ends free also at the interior fractions k / pieces, pieces from the
    longest such segment of the batch over ``resolution``. Returns the number of point tests."""
    m, n1 = X.shape[0], X.shape[1]
    P = np.empty((m, n1, 3))
    ok = np.empty((m, n1), np.bool_)
    checks = 0
    for i in range(m):
        for t in range(n1):
            for c in range(3):
                P[i, t, c] = X[i, t, pos[c]] if c < pos.shape[0] else pad[c]
            inside = True
            for c in range(3):
                v = P[i, t, c]
                if not (v >= low[c] and v <= high[c]) or (open_box and not np.isfinite(v)):
                    inside = False
            if inside:
                checks += 1
                ok[i, t] = _point_free(P[i, t, 0], P[i, t, 1], P[i, t, 2], L, cL, R, cR, halves, r2)
            else:
                ok[i, t] = False
    longest = 0.0
    for i in range(m):
        for t in range(n1 - 1):
            if ok[i, t] and ok[i, t + 1]:
                s = 0.0
                for c in range(3):
                    dc = P[i, t + 1, c] - P[i, t, c]
                    s += dc * dc
                longest = max(longest, np.sqrt(s))
    pieces = int(np.ceil(longest / resolution))
    step = 1.0 / pieces if pieces > 1 else 0.0
    for i in range(m):
        if not ok[i, 0]:
            out[i] = -1
            continue
        first = n1 - 1
        for t in range(n1 - 1):
            free = ok[i, t] and ok[i, t + 1]
            if free and pieces > 1:
                for k in range(1, pieces):
                    s = k * step
                    checks += 1
                    if not _point_free(P[i, t, 0] + (P[i, t + 1, 0] - P[i, t, 0]) * s,
                                       P[i, t, 1] + (P[i, t + 1, 1] - P[i, t, 1]) * s,
                                       P[i, t, 2] + (P[i, t + 1, 2] - P[i, t, 2]) * s,
                                       L, cL, R, cR, halves, r2):
                        free = False
                        break
            if not free:
                first = t
                break
        out[i] = first
    return checks


@_jit
def _metric_row(X, r, x, S, s, c, dx):
    """V_x(X[r]) = 1/2 dx'S dx + s'dx + c, dx = X[r] - x (dx: scratch)."""
    d = x.shape[0]
    for i in range(d):
        dx[i] = X[r, i] - x[i]
    quad = 0.0
    lin = 0.0
    for i in range(d):
        t = 0.0
        for j in range(d):
            t += dx[j] * S[j, i]
        quad += t * dx[i]
        lin += dx[i] * s[i]
    return (0.5 * quad + lin) + c


@_jit
def metric_rows_to(X, rows, x, S, s, c, out):
    """out[a] = V_x(X[rows[a]]) (one LQR about x: :func:`_metric_row`)."""
    dx = np.empty(x.shape[0])
    for a in range(rows.shape[0]):
        out[a] = _metric_row(X, rows[a], x, S, s, c, dx)


@_jit
def metric_to(X, x, S, s, c, out):
    """out[r] = V_x(X[r]) for every row of X (:func:`_metric_row`)."""
    dx = np.empty(x.shape[0])
    for r in range(X.shape[0]):
        out[r] = _metric_row(X, r, x, S, s, c, dx)


@_jit
def metric_from(x, X, S, entry, rows, out):
    """out[a] = V_j(x) = 1/2 (x - X[j])' S_e (x - X[j]) for j = rows[a], S_e = S[entry[j]] the
    LQR of node j's entry (S stacked by entry: a few kB in cache, not a gather from every node's)."""
    d = x.shape[0]
    dx = np.empty(d)
    for a in range(rows.shape[0]):
        r = rows[a]
        Se = S[entry[r]]
        for i in range(d):
            dx[i] = x[i] - X[r, i]
        quad = 0.0
        for i in range(d):
            t = 0.0
            for j in range(d):
                t += dx[i] * Se[i, j] * dx[j]
            quad += t
        out[a] = 0.5 * quad


@_jit
def not_on_branch(parent, i, rows, out):
    """out[a] = rows[a] is not node i or one of its ancestors (parent: -1 at the root)."""
    depth = 0
    k = i
    while k >= 0:
        depth += 1
        k = parent[k]
    chain = np.empty(depth, np.int64)
    k, depth = i, 0
    while k >= 0:
        chain[depth] = k
        depth += 1
        k = parent[k]
    for a in range(rows.shape[0]):
        out[a] = True
        for t in range(depth):
            if chain[t] == rows[a]:
                out[a] = False
                break


@_jit
def rollout_row(Phi, Gk, K, dx0, g, target, n, reached, X, U):
    """One linear steer materialised (:meth:`.linear_steer.LinearSteer._rollout`): X[k] = target +
    Phi[k] dx0 + G[k] g (k <= n; after n the end state, the target when reached), U[k] = K dx_k
    for k < n, zero after. X (N+1, d), U (N, nu)."""
    d, nu = dx0.shape[0], K.shape[0]
    moving = False
    for i in range(d):
        moving = moving or g[i] != 0.0
    dx = np.empty(d)
    for k in range(n + 1):
        for i in range(d):
            t = 0.0
            for j in range(d):
                t += Phi[k, i, j] * dx0[j]
            if moving:
                s = 0.0
                for j in range(d):
                    s += Gk[k, i, j] * g[j]
                t += s
            dx[i] = t
        if k < n:
            for a in range(nu):
                u = 0.0
                for j in range(d):
                    u += dx[j] * K[a, j]
                U[k, a] = u
        if k == n and reached:
            for i in range(d):
                dx[i] = 0.0
        for i in range(d):
            X[k, i] = target[i] + dx[i]
    for k in range(n + 1, X.shape[0]):
        for i in range(d):
            X[k, i] = X[n, i]
    for k in range(n, U.shape[0]):
        for a in range(nu):
            U[k, a] = 0.0


@_jit
def edge_cost(states, controls, target, Q, R):
    """1/2 sum_k (x_k - target)'Q(x_k - target) + u_k'R u_k over the edge's steps (k < n)."""
    n, d, nu = controls.shape[0], states.shape[1], controls.shape[1]
    qs = 0.0
    for k in range(n):
        for i in range(d):
            t = 0.0
            for j in range(d):
                t += Q[i, j] * (states[k, j] - target[j])
            qs += (states[k, i] - target[i]) * t
    rs = 0.0
    for k in range(n):
        for a in range(nu):
            t = 0.0
            for b in range(nu):
                t += R[a, b] * controls[k, b]
            rs += controls[k, a] * t
    return 0.5 * (qs + rs)
