"""The nonlinear MPC problem of the paper as CasADi NLPs: single and multiple shooting.

Problem (paper Eqs. singleshootingmpc, ellconfull, ellconful2l), stage k = 0..N-1, horizon N = Np:

    min_U   sum_k (x_k - r_k)' Q (x_k - r_k) + (u_k - v_k)' R (u_k - v_k) + (x_N - r_N)' P_N (x_N - r_N)
    s.t.    x_0 = measured state,  x_{k+1} = F(x_k, u_k)       (F: one RK4 step, a CasADi Function)
            u_k in U = [u_min, u_max]                            (the box the solver projects on)
            (p_k - c_jk)' P_j (p_k - c_jk) >= 1   for k = 1..N, every keep-out j
                                                                 (p_k = position rows of x_k,
                                                                  c_jk = centre of j at stage k's time)

``r``/``v`` are the reference states/inputs, ``P_N`` the DARE solution (terminal weight). The stage-0
state term is a constant and left out. Everything time-varying is a parameter:

    p = [x0 (nx), vec(R) (nx (N+1)), vec(V) (nu N), vec(C) (d M N), vec(P_1..P_M) (M d d), theta]
    with C[:, j + M (k-1)] = c_jk (the shapes P_j are parameters too: keep-outs can be swapped
    without rebuilding a solver, see NonlinearMPC.set_keepouts) and theta the step's model
    parameters (a step F(x, u, theta), e.g. the payload mass; empty for a step F(x, u))

Single shooting (:func:`single_shooting`): variables U only; the predicted states come from calling
the one small step Function ``F`` N times (never one expanded expression of the horizon).
Multiple shooting (:func:`multiple_shooting`): variables ``[x0, u0, x1, u1, ..., u_{N-1}, x_N]``
and constraints ordered stage by stage, ``[gap_0, x_0 - x0bar, gap_1, keep-outs(x_1), ...,
gap_{N-1}, keep-outs(x_{N-1}), keep-outs(x_N)]`` with ``gap_k = x_{k+1} - F(x_k, u_k)``: the order
HPIPM's and fatrop's structure detection need (nmpc-timings.md).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from ..validation import as_array, check_symmetric_psd
from ..errors import InputError, ShapeError


@dataclass(frozen=True)
class OcpSpec:
    """Sizes, weights, bounds and keep-out shapes of one MPC problem (all numeric but ``step``).

    ``step``: CasADi Function (x, u) -> x_next, or (x, u, theta) -> x_next with model parameters
    theta (a block of the NLP parameter, :meth:`parameter`). ``Q`` (nx, nx), ``R`` (nu, nu), ``P_N`` (nx, nx)
    weights; ``u_min``/``u_max`` (nu,) the set U; ``positions`` the d state rows the keep-outs act
    on; ``shapes`` (M, d, d) the keep-outs' shape matrices (centres are parameters).
    """

    step: ca.Function
    N: int
    Q: np.ndarray
    R: np.ndarray
    P_N: np.ndarray
    u_min: np.ndarray
    u_max: np.ndarray
    positions: tuple[int, ...] = (0, 1, 2)
    shapes: np.ndarray = field(default_factory=lambda: np.zeros((0, 3, 3)))
    margin: float = 0.0       # keep-outs enforced as (p - c)' P (p - c) >= 1 + margin

    def __post_init__(self):
        if not isinstance(self.step, ca.Function) or self.step.n_in() not in (2, 3) or self.step.n_out() < 1:
            raise InputError("step", self.step, "expected a CasADi Function (x, u) -> x_next or (x, u, theta) -> x_next")
        nx, nu = self.step.size1_in(0), self.step.size1_in(1)
        if self.step.size1_out(0) != nx:
            raise ShapeError("step", self.step, f"output has {self.step.size1_out(0)} rows, the state {nx}")
        if int(self.N) < 1:
            raise InputError("horizon", self.N, "the prediction horizon must be >= 1 step")
        object.__setattr__(self, "N", int(self.N))
        object.__setattr__(self, "Q", check_symmetric_psd(_matrix(self.Q, "Q", nx), "Q"))
        object.__setattr__(self, "R", check_symmetric_psd(_matrix(self.R, "R", nu), "R", strict=True))
        object.__setattr__(self, "P_N", check_symmetric_psd(_matrix(self.P_N, "P_N", nx), "P_N"))
        lo = as_array(self.u_min, "u_min", (nu,), allow_nonfinite=True)
        hi = as_array(self.u_max, "u_max", (nu,), allow_nonfinite=True)
        if np.any(np.isnan(lo)) or np.any(np.isnan(hi)) or np.any(lo > hi):
            raise InputError("input bounds", (lo, hi), "need u_min <= u_max and no NaN")
        object.__setattr__(self, "u_min", lo)
        object.__setattr__(self, "u_max", hi)
        pos = tuple(int(i) for i in self.positions)
        if not pos or any(i < 0 or i >= nx for i in pos):
            raise InputError("positions", self.positions, f"state rows in 0..{nx - 1}")
        object.__setattr__(self, "positions", pos)
        shapes = as_array(self.shapes, "shapes", (None, len(pos), len(pos)))
        object.__setattr__(self, "shapes", shapes)
        if not (np.isfinite(self.margin) and self.margin >= 0):
            raise InputError("keepout_margin", self.margin, "must be a finite number >= 0")

    @property
    def nx(self) -> int:
        return self.step.size1_in(0)

    @property
    def nu(self) -> int:
        return self.step.size1_in(1)

    @property
    def n_theta(self) -> int:
        """Model parameters of the step (0 for a step (x, u))."""
        return self.step.size1_in(2) if self.step.n_in() == 3 else 0

    def weight_vector(self, P_N=None) -> np.ndarray:
        """[vec P_N, vec Q, vec R] (row-major): the values of the symbolic weights of
        :attr:`Nlp.terminal_cost` (``P_N`` default: the spec's)."""
        P_N = self.P_N if P_N is None else P_N
        return np.concatenate([np.ravel(np.asarray(m, float)) for m in (P_N, self.Q, self.R)])

    @property
    def n_obstacles(self) -> int:
        return self.shapes.shape[0]

    @property
    def dim(self) -> int:
        return len(self.positions)

    @property
    def n_keepout(self) -> int:
        """Keep-out constraints in the horizon: one per obstacle and stage 1..N."""
        return self.n_obstacles * self.N

    def parameter(self, x0, Xref, Uref, centers, shapes=None, theta=None) -> np.ndarray:
        """The parameter vector ``p``: ``Xref`` (N+1, nx), ``Uref`` (N, nu), ``centers`` (N, M, d)
        (stage 1..N), ``shapes`` (M, d, d) (default: the spec's ``shapes``; a parameter so that
        keep-outs can change without rebuilding the solver), ``theta`` (n_theta,) the step's model
        parameters (required when the step has them)."""
        shapes = self.shapes if shapes is None else shapes
        theta = np.zeros(0) if theta is None and not self.n_theta else theta
        theta = as_array(theta, "theta", (self.n_theta,))
        return np.concatenate([np.asarray(x0, float).ravel(), np.asarray(Xref, float).ravel(),
                               np.asarray(Uref, float).ravel(), np.asarray(centers, float).ravel(),
                               np.asarray(shapes, float).ravel(), theta])

    @property
    def n_param(self) -> int:
        return (self.nx * (self.N + 2) + self.nu * self.N + self.dim * self.n_keepout
                + self.n_obstacles * self.dim ** 2 + self.n_theta)


# Padding obstacles (keep-out slots the current keep-outs do not fill): a sphere of radius
# DUMMY_RADIUS whose centre sits 2 radii from the measured position at every step, so
# h = (p-c)'P(p-c) stays ~4 >= 1 over the horizon with a gradient of ~4 / DUMMY_RADIUS: inactive and
# harmless to scaling.
DUMMY_RADIUS = 100.0


def padded_shapes(shapes: np.ndarray, slots: int) -> np.ndarray:
    """(slots, 3, 3): the keep-outs' shape matrices ``shapes`` (M, 3, 3), then the dummies'."""
    shapes = np.asarray(shapes, float).reshape(-1, 3, 3)
    dummy = np.broadcast_to(np.eye(3) / DUMMY_RADIUS**2, (slots - shapes.shape[0], 3, 3))
    return np.concatenate([shapes, dummy])


def padded_centers(centers: np.ndarray, slots: int, position: np.ndarray) -> np.ndarray:
    """(N, slots, 3): the keep-outs' centres per stage ``centers`` (N, M, 3), then the dummies' (far
    from the measured ``position``)."""
    n_dummy = slots - centers.shape[1]
    if not n_dummy:
        return centers
    far = np.asarray(position, float) + np.array([2 * DUMMY_RADIUS, 0.0, 0.0])
    return np.concatenate([centers, np.broadcast_to(far, (centers.shape[0], n_dummy, 3))], axis=1)


def _matrix(value, name: str, n: int) -> np.ndarray:
    arr = as_array(value, name)
    if arr.ndim == 1:
        if arr.size != n:
            raise ShapeError(name, value, f"expected {n} diagonal weights or an {n}x{n} matrix")
        return np.diag(arr)
    return as_array(arr, name, (n, n))


@dataclass
class Nlp:
    """A CasADi NLP plus the bounds and index maps a controller needs to warm-start it."""

    kind: str                 # "ss" | "ms"
    spec: OcpSpec
    nlp: dict                 # {"x", "f", "g", "p"} (MX)
    lbx: np.ndarray
    ubx: np.ndarray
    lbg: np.ndarray
    ubg: np.ndarray
    u_index: np.ndarray       # (N, nu) positions of u_k in the variables
    x_index: np.ndarray | None  # (N+1, nx) positions of x_k (multiple shooting only)
    keepout_rows: np.ndarray  # (N, M) rows of the keep-out constraints of stages 1..N
    gap_rows: np.ndarray | None  # (N, nx) rows of the gap constraints (multiple shooting only)
    residuals: ca.Function | None = None   # (w, p) -> least-squares residuals r, f = |r|^2
    # (f with the weights symbolic, their symbol [vec P_N, vec Q, vec R] (row-major), see
    # OcpSpec.weight_vector): one compiled problem serves every weight
    terminal_cost: tuple | None = None

    @property
    def n_var(self) -> int:
        return self.lbx.size

    @property
    def n_con(self) -> int:
        return self.lbg.size

    def violation(self, w: np.ndarray, g: np.ndarray) -> float:
        """The largest bound violation of variables ``w`` and constraint values ``g`` (0 when feasible)."""
        return float(max(0.0, np.max(self.lbg - g, initial=0.0), np.max(g - self.ubg, initial=0.0),
                         np.max(self.lbx - w, initial=0.0), np.max(w - self.ubx, initial=0.0)))

    def shift_variables(self) -> np.ndarray:
        """Index map ``w_new = w_old[map]``: every stage moves one step forward, the last repeats."""
        out = np.arange(self.n_var)
        out[self.u_index[:-1].ravel()] = self.u_index[1:].ravel()
        if self.x_index is not None:
            out[self.x_index[:-1].ravel()] = self.x_index[1:].ravel()
        return out

    def shift_constraints(self) -> np.ndarray:
        """Index map ``lam_new = lam_old[map]`` for the constraint multipliers."""
        out = np.arange(self.n_con)
        if self.keepout_rows.size:
            out[self.keepout_rows[:-1].ravel()] = self.keepout_rows[1:].ravel()
        if self.gap_rows is not None:
            out[self.gap_rows[:-1].ravel()] = self.gap_rows[1:].ravel()
        return out


class _Symbols:
    """The parameter vector split into its named blocks (MX)."""

    def __init__(self, spec: OcpSpec):
        nx, nu, N, d, M = spec.nx, spec.nu, spec.N, spec.dim, spec.n_obstacles
        self.p = ca.MX.sym("p", spec.n_param)
        sizes = [nx, nx * (N + 1), nu * N, d * M * N, M * d * d, spec.n_theta]
        x0, xr, ur, cs, ps, theta = ca.vertsplit(self.p, list(np.cumsum([0] + sizes)))
        self.x0 = x0
        self.theta = theta
        # parameter() flattens (N+1, nx) row-major, so column k of this (nx, N+1) reshape is r_k
        self.Xr = ca.reshape(xr, nx, N + 1)
        self.Ur = ca.reshape(ur, nu, N)
        self.C = ca.reshape(cs, d, M * N)
        # parameter() flattens (M, d, d) row-major; the shapes are symmetric, so the reshape's
        # transpose does not matter
        self.P = [ca.reshape(ps[j * d * d:(j + 1) * d * d], d, d) for j in range(M)]


def _step(spec: OcpSpec, sym: "_Symbols", x, u):
    """x_{k+1} = F(x_k, u_k[, theta])."""
    return spec.step(x, u, sym.theta) if spec.n_theta else spec.step(x, u)


def _keepouts(spec: OcpSpec, x, sym: "_Symbols", k: int):
    """(M,) values (p - c)' P (p - c) of stage k >= 1 (>= 1 is free), paper Eq. ellconful2l."""
    pos = ca.vertcat(*[x[i] for i in spec.positions])
    M = spec.n_obstacles
    vals = []
    for j in range(M):
        e = pos - sym.C[:, j + M * (k - 1)]
        vals.append(ca.bilin(sym.P[j], e, e))
    return ca.vertcat(*vals) if vals else ca.MX(0, 1)


def single_shooting(spec: OcpSpec) -> Nlp:
    """The paper's formulation: variables U = [u_0 .. u_{N-1}] (stacked), box U, keep-outs in g."""
    nx, nu, N, M = spec.nx, spec.nu, spec.N, spec.n_obstacles
    sym = _Symbols(spec)
    Xr, Ur = sym.Xr, sym.Ur
    U = ca.MX.sym("U", nu, N)
    Qd, Rd, Pd = ca.DM(spec.Q), ca.DM(spec.R), ca.DM(spec.P_N)
    LQ, LR, LP = (ca.DM(_sqrt_psd(m)) for m in (spec.Q, spec.R, spec.P_N))
    weights = ca.MX.sym("weights", 2 * nx * nx + nu * nu)
    PN, Qs, Rs = (ca.reshape(blk, n, n).T for blk, n in
                  zip(ca.vertsplit(weights, [0, nx * nx, 2 * nx * nx, 2 * nx * nx + nu * nu]), (nx, nx, nu)))
    J, g, res = 0, [], []
    J_terminal = 0
    x = sym.x0
    for k in range(N):
        du = U[:, k] - Ur[:, k]
        J += ca.bilin(Rd, du, du)
        res.append(LR @ du)
        x = _step(spec, sym, x, U[:, k])
        e = x - Xr[:, k + 1]
        W, L = (Pd, LP) if k == N - 1 else (Qd, LQ)
        J += ca.bilin(W, e, e)
        J_terminal += ca.bilin(PN if k == N - 1 else Qs, e, e) + ca.bilin(Rs, du, du)
        res.append(L @ e)
        g.append(_keepouts(spec, x, sym, k + 1))
    w = ca.vec(U)
    nk = M * N
    u_index = np.arange(nu * N).reshape(N, nu)
    return Nlp(kind="ss", spec=spec, nlp={"x": w, "f": J, "g": ca.vertcat(*g), "p": sym.p},
               lbx=np.tile(spec.u_min, N), ubx=np.tile(spec.u_max, N),
               lbg=np.full(nk, 1.0 + spec.margin), ubg=np.full(nk, np.inf), u_index=u_index, x_index=None,
               keepout_rows=np.arange(nk).reshape(N, M), gap_rows=None,
               residuals=ca.Function("residuals", [w, sym.p], [ca.vertcat(*res)]),
               terminal_cost=(J_terminal, weights))


def multiple_shooting(spec: OcpSpec, mapped: bool = False) -> Nlp:
    """States and inputs as variables, stage-by-stage ordering (module doc). ``mapped``: the N steps
    as one ``Function.map`` call (same values; measured no faster in bench-mpc, so off)."""
    nx, nu, N, M = spec.nx, spec.nu, spec.N, spec.n_obstacles
    sym = _Symbols(spec)
    Xr, Ur = sym.Xr, sym.Ur
    X = [ca.MX.sym(f"x{k}", nx) for k in range(N + 1)]
    U = [ca.MX.sym(f"u{k}", nu) for k in range(N)]
    Qd, Rd, Pd = ca.DM(spec.Q), ca.DM(spec.R), ca.DM(spec.P_N)
    w, g, lbg, ubg = [], [], [], []
    gap_rows, keep_rows = [], []
    row, J = 0, 0
    # one mapped call of the step for the whole horizon: its Jacobian is one mapped jac_F call
    # instead of N separate nodes (CasADi's per-node bookkeeping dominated the constraint Jacobian)
    X_next = None
    if mapped:
        theta = (ca.repmat(sym.theta, 1, N),) if spec.n_theta else ()
        X_next = spec.step.map(N)(ca.horzcat(*X[:N]), ca.horzcat(*U), *theta)
    for k in range(N):
        w += [X[k], U[k]]
        g.append(X[k + 1] - (X_next[:, k] if mapped else _step(spec, sym, X[k], U[k])))
        lbg.append(np.zeros(nx))
        ubg.append(np.zeros(nx))
        gap_rows.append(np.arange(row, row + nx))
        row += nx
        if k == 0:
            g.append(X[0] - sym.x0)
            lbg.append(np.zeros(nx))
            ubg.append(np.zeros(nx))
            row += nx
        else:
            g.append(_keepouts(spec, X[k], sym, k))
            lbg.append(np.full(M, 1.0 + spec.margin))
            ubg.append(np.full(M, np.inf))
            keep_rows.append(np.arange(row, row + M))
            row += M
        du = U[k] - Ur[:, k]
        J += ca.bilin(Rd, du, du)
        if k > 0:
            e = X[k] - Xr[:, k]
            J += ca.bilin(Qd, e, e)
    w.append(X[N])
    e = X[N] - Xr[:, N]
    J += ca.bilin(Pd, e, e)
    g.append(_keepouts(spec, X[N], sym, N))
    lbg.append(np.full(M, 1.0 + spec.margin))
    ubg.append(np.full(M, np.inf))
    keep_rows.append(np.arange(row, row + M))
    nz = nx + nu
    x_index = np.array([[k * nz + i for i in range(nx)] for k in range(N + 1)])
    u_index = np.array([[k * nz + nx + i for i in range(nu)] for k in range(N)])
    lbx = np.full((N + 1) * nx + N * nu, -np.inf)
    ubx = np.full_like(lbx, np.inf)
    lbx[u_index.ravel()] = np.tile(spec.u_min, N)
    ubx[u_index.ravel()] = np.tile(spec.u_max, N)
    return Nlp(kind="ms", spec=spec, nlp={"x": ca.vertcat(*w), "f": J, "g": ca.vertcat(*g), "p": sym.p},
               lbx=lbx, ubx=ubx, lbg=np.concatenate(lbg), ubg=np.concatenate(ubg),
               u_index=u_index, x_index=x_index,
               keepout_rows=np.array(keep_rows, dtype=int).reshape(N, M),
               gap_rows=np.array(gap_rows, dtype=int))


def gauss_newton_hessian(problem: Nlp, upper: bool = False) -> ca.Function:
    """The constant Gauss-Newton Hessian of the multiple-shooting Lagrangian, lam_f * blkdiag(2Q, 2R,
    2P_N) (the keep-out and dynamics curvature is dropped): ``hess_lag`` for sqpmethod / ipopt."""
    if problem.kind != "ms":
        raise InputError("formulation", problem.kind, "the constant Gauss-Newton Hessian needs multiple shooting")
    spec = problem.spec
    H = np.zeros((problem.n_var, problem.n_var))
    for k in range(1, spec.N + 1):
        ii = problem.x_index[k]
        H[np.ix_(ii, ii)] = 2 * (spec.P_N if k == spec.N else spec.Q)
    for k in range(spec.N):
        ii = problem.u_index[k]
        H[np.ix_(ii, ii)] = 2 * spec.R
    if upper:
        H = np.triu(H)
    w, p = problem.nlp["x"], problem.nlp["p"]
    lam_f = ca.MX.sym("lam_f")
    lam_g = ca.MX.sym("lam_g", problem.n_con)
    return ca.Function("hess_gn", [w, p, lam_f, lam_g], [lam_f * ca.sparsify(ca.DM(H))],
                       ["x", "p", "lam_f", "lam_g"], ["hess_gamma_x_x"])


def _sqrt_psd(m: np.ndarray) -> np.ndarray:
    """L' with L L' = m for a PSD m (eigen-decomposition: also for singular m)."""
    vals, vecs = np.linalg.eigh(0.5 * (m + m.T))
    return (vecs * np.sqrt(np.clip(vals, 0, None))).T
