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
def steer_rows(V, W, V0, W0, x_op, drift, D, T, start, stop, tol, N, steps, reached, cost, G):
    """Rows start..stop of a linear steer batch, all on one entry's packed forms (V, W on z =
    [dx0; g], V0, W0 on dx0: :class:`.linear_steer.SteerForms`), dx0 = D[r], target T[r]:
    G[r] = g = (T[r] - x_op) @ drift; steps = the first k <= N with 2 V_k <= tol max(2 V_0, 2e-12)
    (else N, not reached); cost = 1/2 W[steps] zz (zz: z's packed products)."""
    zz = np.empty(V.shape[1])
    for r in range(start, stop):
        moving = _drift(T, r, x_op, drift, G[r])
        p = _packed_products(D, G, r, moving, zz)
        Vp = V if moving else V0
        n = N
        hit = False
        thr = 0.0
        for k in range(N + 1):
            v = 0.0
            for t in range(p):
                v += Vp[k, t] * zz[t]
            if k == 0:
                thr = tol * max(v, 2e-12)
            if v <= thr:
                n = k
                hit = True
                break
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
