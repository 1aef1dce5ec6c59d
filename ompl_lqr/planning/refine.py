"""LQ trajectory refinement among keep-outs: the flown cost's own optimum near a flight.

    ref = refine(problem, flight)          # a Trajectory (full robot state) or None

The benchmark's flown cost is sum_k h (1/2 e'Qe + 1/2 u'Ru) about the goal (:mod:`.postprocess`).
Re-timing a path flies it at a cruise the tracker chooses; this module asks what that cost allows
near a given flight (a re-timed plan, any planner's): sequential convex programming with OSQP on
the planned model linearised about the goal (hover: the locked-arm base), with

* the start state (velocity and rates included) fixed, inputs inside the actuator limits, the
  velocities and rates inside the planning bounds, positions inside the workspace;
* every keep-out near the current iterate replaced at each step by the half-space beyond its
  tangent plane there (an ellipsoid: the plane at the boundary point along the ray from its centre,
  at the centre's position at that step's time, so moving keep-outs count where they are; a mesh:
  :meth:`~ompl_lqr.scene.mesh.MeshObstacle.separating_planes`, moved out by the robot ball; each
  plane moved ``margin`` further). Each half-space lies
  outside its (convex) keep-out, so every iterate that meets them is free at the samples;
* a trust region on the positions (``trust`` metres from the last iterate), and the discrete LQR
  tail as the terminal cost.

The result is a reference for :func:`~.retiming.track_reference`: the caller flies it on the
nonlinear model and checks that flight like any other (the samples' planes do not cover the chords
between samples; ``margin`` and the dense check after the flight do). The refinement keeps the
flight's homotopy: it is a local optimiser, not a planner.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import osqp
import scipy.sparse as sps

from ..errors import InputError
from ..lqr import dlqr
from ..model.discretize import series_discretization
from ..trajectory import Trajectory


@dataclass(frozen=True)
class RefineOptions:
    h: float = 0.2            # s: the optimisation's step (0.1 s: ~1 % cheaper, ~4x the time)
    extra_time: float = 20.0  # s: horizon = the flight's duration + this (2 s cut moving_start's optimum: 6 % dearer)
    iterations: int = 8       # convex steps
    trust: float = 0.5        # m: how far positions may move from the last iterate per step
    margin: float = 0.03      # m: beyond each tangent plane (covers the chords between samples)
    near: float = 0.6         # m: keep-outs within this clearance of an iterate's point get a plane
    tol: float = 1e-3         # relative cost change that ends the iterations


def refine(problem, flight: Trajectory, options: RefineOptions = RefineOptions()) -> Trajectory | None:
    """The LQ-optimal reference near ``flight`` (module doc); None when no convex step solves."""
    space = problem.space
    if space.nx != 12:
        raise InputError("problem", space.nx, "refinement plans the 12-state base (planned='base')")
    h = options.h
    t0 = float(problem.start_time)
    N = int(np.ceil((flight.t[-1] - flight.t[0] + options.extra_time) / h - 1e-9))
    times = t0 + h * np.arange(N + 1)
    warm = np.array([space.project(flight.state_at(min(t, flight.t[-1])))[:3] for t in times])
    qp = _LQProblem(problem, N, h)
    best, best_cost, cost = None, np.inf, np.inf
    for _ in range(options.iterations):
        planes = _planes(problem.checker.keepouts, warm, times, options)
        sol = qp.solve(planes, warm, options.trust)
        if sol is None:
            break
        e, u, new_cost = sol
        if new_cost < best_cost:
            best, best_cost = (e, u), new_cost
        warm = (e + problem.goal)[:, :3]
        if abs(cost - new_cost) <= options.tol * abs(new_cost):
            break
        cost = new_cost
    if best is None:
        return None
    e, u = best
    x = space.embed(e + problem.goal)
    us = space.embed_inputs(np.vstack([u, np.zeros((1, u.shape[1]))]))
    return Trajectory(times, x, us, {"kind": "refined", "source": "lq_refinement", "lq_cost": float(best_cost)})


class _LQProblem:
    """The fixed part of the QP: cost, dynamics about the goal, rate/input/workspace bounds. The
    variables are z = [e_0..e_N, u_0..u_{N-1}], e = x - x_goal."""

    def __init__(self, problem, N: int, h: float):
        sp = problem.space
        d, m = sp.nx, sp.nu
        self.N, self.d, self.m, self.goal = N, d, m, problem.goal
        A, B = sp.dynamics.jacobians(problem.goal, np.zeros(m))
        Ad, Bd = series_discretization(np.asarray(A, float), np.asarray(B, float), h)
        tail = dlqr(Ad, Bd, h * sp.Q, h * sp.R).S
        self.P = sps.block_diag([sps.kron(sps.eye(N), h * sp.Q), sps.csc_matrix(tail),
                                 sps.kron(sps.eye(N), h * sp.R)], format="csc")
        n_e = (N + 1) * d
        self.n_e, self.n_z = n_e, n_e + N * m
        dyn = sps.hstack([sps.kron(sps.eye(N + 1), -sps.eye(d)) + sps.kron(sps.eye(N + 1, k=-1), sps.csc_matrix(Ad)),
                          sps.kron(sps.vstack([sps.csc_matrix((1, N)), sps.eye(N)]), sps.csc_matrix(Bd))])
        eq = np.concatenate([-(problem.start - problem.goal), np.zeros(N * d)])
        box = sps.eye(self.n_z, format="csc")          # every state coordinate and input bounded
        lo_x, hi_x = sp.low - problem.goal, sp.high - problem.goal
        lo_x = np.minimum(lo_x, problem.start - problem.goal)     # a start outside the box stays feasible
        hi_x = np.maximum(hi_x, problem.start - problem.goal)
        self.fixed = (sps.vstack([dyn, box], format="csc"),
                      np.concatenate([eq, np.tile(lo_x, N + 1), np.tile(sp.u_low, N)]),
                      np.concatenate([eq, np.tile(hi_x, N + 1), np.tile(sp.u_high, N)]))
        pos_cols = (np.arange(N + 1)[:, None] * d + np.arange(3)[None]).ravel()
        self.trust_rows = sps.csc_matrix((np.ones(pos_cols.size), (np.arange(pos_cols.size), pos_cols)),
                                         shape=(pos_cols.size, self.n_z))

    def solve(self, planes, warm: np.ndarray, trust: float):
        """One convex step: ``planes`` (rows k, normals n, offsets b: n'p_k >= b), positions within
        ``trust`` of ``warm`` (N+1, 3). Returns (e (N+1, d), u (N, m), cost) or None."""
        A0, lo0, hi0 = self.fixed
        N, d = self.N, self.d
        w = (warm - self.goal[:3]).ravel()
        rows, normals, offsets = planes
        cols = rows[:, None] * d + np.arange(3)[None]
        plane_rows = sps.csc_matrix((normals.ravel(), (np.repeat(np.arange(len(rows)), 3), cols.ravel())),
                                    shape=(len(rows), self.n_z))
        shift = normals @ self.goal[:3]                # n'(e + g) >= b  <=>  n'e >= b - n'g
        A = sps.vstack([A0, self.trust_rows, plane_rows], format="csc")
        lo = np.concatenate([lo0, w - trust, offsets - shift])
        hi = np.concatenate([hi0, w + trust, np.full(len(rows), np.inf)])
        solver = osqp.OSQP()
        try:
            solver.setup(self.P, np.zeros(self.n_z), A, lo, hi, verbose=False, eps_abs=1e-5, eps_rel=1e-5,
                         max_iter=20_000, polishing=True)
        except osqp.OSQPException:   # OSQP refuses the data (e.g. a KKT factorisation failure): no step
            return None
        res = solver.solve(raise_error=False)
        if res.info.status not in ("solved", "solved inaccurate") or res.x is None:
            return None
        z = res.x
        return z[:self.n_e].reshape(N + 1, d), z[self.n_e:].reshape(N, self.m), float(res.info.obj_val)


def _planes(keepouts, points: np.ndarray, times: np.ndarray, options: RefineOptions):
    """(rows, normals (K, 3), offsets (K,)): a half-space n'p >= b per (sample, nearby keep-out)
    (module doc), from sample 1 on (the start is fixed)."""
    rows, normals, offsets = [np.zeros(0, int)], [np.zeros((0, 3))], [np.zeros(0)]
    ells = keepouts.ellipsoids
    if len(ells):
        centres = ells.centers_at(times, len(times))                 # (N+1, M, 3)
        dvec = points[:, None, :] - centres
        # a sample on a centre has no ray to the surface: any direction gives a valid tangent plane
        dvec[np.linalg.norm(dvec, axis=2) < 1e-9] = (0.0, 0.0, 1e-6)
        q = np.einsum("nmi,mij,nmj->nm", dvec, ells.P, dvec)
        clearance = (np.sqrt(q) - 1.0) * ells.semi_axes[None, :, 0]
        k, j = np.nonzero(clearance[1:] < options.near)
        k += 1
        g = np.einsum("kij,kj->ki", ells.P[j], dvec[k, j])       # the gradient's direction at the iterate
        norm = np.linalg.norm(g, axis=1)
        n = g / norm[:, None]
        rows.append(k)
        normals.append(n)
        offsets.append(np.einsum("ki,ki->k", n, centres[k, j]) + np.sqrt(q[k, j]) / norm + options.margin)
    radius = keepouts.inflation.robot_radius
    for obstacle in keepouts.meshes.obstacles:
        n_all, b_all = obstacle.separating_planes(points)
        gap = np.einsum("ij,ij->i", n_all, points) - b_all - radius
        k = np.nonzero(gap[1:] < options.near)[0] + 1
        rows.append(k)
        normals.append(n_all[k])
        offsets.append(b_all[k] + radius + options.margin)
    return np.concatenate(rows), np.concatenate(normals), np.concatenate(offsets)
