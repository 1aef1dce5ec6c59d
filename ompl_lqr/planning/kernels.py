"""Compiled (numba) kernels of LQR-RRT*'s per-iteration hot path.

One iteration makes a few dozen small numpy calls (docs/planning.md "Performance"): their fixed
cost per call, not the arithmetic, bounds the iteration time. These loops fuse them: the LQR
metric to every node (the per-entry X'SX rows extended and V written in one pass), the k smallest
values of V, and a linear steer's reach step, cost and input-limit test from its packed forms
(stopping at the reach step instead of evaluating the whole horizon).

Each kernel computes what the numpy expression it replaces computes, in the same order of
operations where that order is the formula's (sums inside a dot product may round differently:
the results agree to rounding). ``ENABLED`` switches them off (the numpy path then runs; it is
the reference tests/test_kernels.py compares the kernels and whole planner trees against).
``cache=True`` keeps the compiled code beside the module, so only the first run compiles.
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
def smallest(V, k):
    """Indices of the k smallest values of V (ties: the earlier index), in increasing value."""
    n = V.shape[0]
    idx = np.empty(k, np.int64)
    val = np.empty(k)
    m = 0
    for r in range(n):
        v = V[r]
        if m == k and not v < val[m - 1]:
            continue
        p = m if m < k else k - 1   # insertion into the sorted front
        while p > 0 and val[p - 1] > v:
            if p < k:
                val[p] = val[p - 1]
                idx[p] = idx[p - 1]
            p -= 1
        val[p] = v
        idx[p] = r
        if m < k:
            m += 1
    return idx[:m]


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
def _packed_products(D, G, r, moving, zz):
    """zz = the packed products z_i z_j (i <= j, row-major) of z = [D[r]; G[r]] (moving) or D[r];
    returns their number."""
    d = D.shape[1]
    w = 2 * d if moving else d
    t = 0
    for i in range(w):
        zi = D[r, i] if i < d else G[r, i - d]
        for j in range(i, w):
            zj = D[r, j] if j < d else G[r, j - d]
            zz[t] = zi * zj
            t += 1
    return t


@_jit
def _lyapunov(S, dx):
    """dx' S dx (twice the LQR cost-to-go)."""
    d = dx.shape[0]
    v = 0.0
    for i in range(d):
        t = 0.0
        for j in range(d):
            t += S[i, j] * dx[j]
        v += dx[i] * t
    return v


@_jit
def steer_rows(Acl, S, W, W0, x_op, drift, D, T, start, stop, tol, N, steps, reached, cost, G):
    """Rows start..stop of a linear steer batch on one entry (closed loop Acl, cost-to-go S, the
    packed cumulative cost forms W on z = [dx0; g], W0 on dx0: :class:`.linear_steer.SteerForms`),
    dx0 = D[r], target T[r]: G[r] = g = (T[r] - x_op) @ drift; dx_{k+1} = Acl dx_k + g, steps =
    the first k <= N with dx_k'S dx_k <= tol max(dx_0'S dx_0, 2e-12) (else N, not reached) — the
    packed V_k forms' test, on the recursion (in cache: no (N+1, p) form to stream); cost =
    1/2 W[steps] zz (zz: z's packed products)."""
    d = D.shape[1]
    zz = np.empty(W.shape[1])
    dx = np.empty(d)
    nxt = np.empty(d)
    for r in range(start, stop):
        moving = _drift(T, r, x_op, drift, G[r])
        for i in range(d):
            dx[i] = D[r, i]
        v0 = _lyapunov(S, dx)
        thr = tol * max(v0, 2e-12)
        n = N
        hit = v0 <= thr
        if hit:
            n = 0
        else:
            for k in range(1, N + 1):
                for i in range(d):
                    t = 0.0
                    for j in range(d):
                        t += Acl[i, j] * dx[j]
                    nxt[i] = t + G[r, i] if moving else t
                for i in range(d):
                    dx[i] = nxt[i]
                if _lyapunov(S, dx) <= thr:
                    n = k
                    hit = True
                    break
        p = _packed_products(D, G, r, moving, zz)
        Wp = W if moving else W0
        w = 0.0
        for t in range(p):
            w += Wp[n, t] * zz[t]
        steps[r], reached[r], cost[r] = n, hit, 0.5 * w


@_jit
def inputs_within(U, U0, D, G, steps, rows, low, high, out):
    """out[a] for row r = rows[a]: every input u_k = K Z_k z (k < steps[r]) inside [low, high]
    (NaN: outside), from the forms U (on z = [D[r]; G[r]]) or U0 (on D[r], when G[r] is zero)."""
    d, nu = D.shape[1], U.shape[1]
    for a in range(rows.shape[0]):
        r = rows[a]
        moving = False
        for i in range(d):
            moving = moving or G[r, i] != 0.0
        ok = True
        for k in range(steps[r]):
            for b in range(nu):
                u = 0.0
                if moving:
                    for t in range(d):
                        u += U[k, b, t] * D[r, t]
                    for t in range(d):
                        u += U[k, b, d + t] * G[r, t]
                else:
                    for t in range(d):
                        u += U0[k, b, t] * D[r, t]
                if not (u <= high[b] and u >= low[b]):
                    ok = False
                    break
            if not ok:
                break
        out[a] = ok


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
def metric_rows_to(X, rows, x, S, s, c, out):
    """out[a] = V_x(X[rows[a]]) = 1/2 dx'S dx + s'dx + c, dx = X[rows[a]] - x (one LQR about x)."""
    d = x.shape[0]
    dx = np.empty(d)
    for a in range(rows.shape[0]):
        r = rows[a]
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
        out[a] = (0.5 * quad + lin) + c


@_jit
def metric_from(x, X, S, rows, out):
    """out[a] = V_j(x) = 1/2 (x - X[j])' S[j] (x - X[j]) for j = rows[a], each node's own S."""
    d = x.shape[0]
    dx = np.empty(d)
    for a in range(rows.shape[0]):
        r = rows[a]
        for i in range(d):
            dx[i] = x[i] - X[r, i]
        quad = 0.0
        for i in range(d):
            t = 0.0
            for j in range(d):
                t += dx[i] * S[r, i, j] * dx[j]
            quad += t
        out[a] = 0.5 * quad


@_jit
def not_on_branch(parent, i, rows):
    """(len(rows),) True where rows[a] is not node i or one of its ancestors (parent: -1 at the root)."""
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
    out = np.ones(rows.shape[0], np.bool_)
    for a in range(rows.shape[0]):
        for t in range(depth):
            if chain[t] == rows[a]:
                out[a] = False
                break
    return out
