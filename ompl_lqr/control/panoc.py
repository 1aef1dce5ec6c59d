"""The paper's solver, PANOC + augmented Lagrangian, through the ``alpaqa`` package's compiled problem.

The single-shooting NLP of :func:`~.ocp.single_shooting` maps one to one onto alpaqa's pieces
(paper, 'Nonlinear MPC using PANOC'): ``subject_to_box`` -> the input set U PANOC projects on,
``subject_to`` -> the keep-outs handled by the ALM (F1(U) in C), ``subject_to_penalty`` -> F2 = 0
(empty here: the problem has no equality constraints). ``desc.compile()`` generates C for the cost,
the constraints and the augmented-Lagrangian gradient (first order only: PANOC needs no Hessian),
builds it with CMake + gcc and loads it; alpaqa caches the library on disk keyed by the serialised
CasADi Functions, in ``<codegen cache>/alpaqa`` (:func:`ompl_lqr.model.codegen.cache_root`) unless
``cache_dir`` says otherwise. The weights Q, R and P_N are parameters (appended to the NLP's p), and
so are the model's parameters when the step has them (the payload mass, ``F(x, u, payload)``), so the
cache key is only the model's structure, the horizon, the keep-out slot count and the input bounds:
a new reference (new DARE solution), new weights or a new payload reuse the compiled problem.

:class:`PanocSolver` is called like a CasADi ``nlpsol`` (``S(x0=, p=, lam_g0=, ...)`` -> dict,
``S.stats()``), so :class:`~.nmpc.NonlinearMPC` treats it like any other solver; ``lam_g`` is
alpaqa's ALM multiplier y, fed back as the next warm start.
"""
from __future__ import annotations

import contextlib
import datetime
import io
import logging
import os
import time
from pathlib import Path

import casadi as ca
import numpy as np

from filelock import FileLock

from ..errors import InputError, SolverError
from .ocp import Nlp

log = logging.getLogger(__name__)

# Tuned on bench-mpc (docs/nmpc.md): L-BFGS memory, PANOC's inner iteration cap, ALM settings.
DEFAULTS = {
    "lbfgs": {"memory": 20},
    "panoc": {"max_iter": 100, "max_no_progress": 10},
    "alm": {"max_iter": 10, "initial_penalty": 1e3, "penalty_update_factor": 10.0,
            "initial_tolerance": 1e-2, "tolerance_update_factor": 0.1, "max_penalty": 1e9},
}


def available() -> bool:
    """True when the ``alpaqa`` package imports (it needs CMake, Ninja and a C compiler to compile)."""
    try:
        import alpaqa  # noqa: F401
    except ImportError:
        return False
    return True


class PanocSolver:
    """alpaqa's ALM + PANOC on the compiled single-shooting problem ``nlp`` (weights parameters:
    ``P_N`` given, Q and R ``nlp.spec``'s). ``options``: {"lbfgs": {...}, "panoc": {...}, "alm": {...}} merged over
    :data:`DEFAULTS`; ``tol`` is the ALM's primal and dual tolerance."""

    def __init__(self, nlp: Nlp, P_N: np.ndarray, *, tol: float, max_iter: int | None = None,
                 max_time: float | None = None, options: dict | None = None, cache_dir=None,
                 name: str = "nmpc_panoc"):
        if nlp.kind != "ss":
            raise InputError("formulation", nlp.kind, "the alpaqa solver takes the single-shooting problem")
        import alpaqa

        self.nlp = nlp
        self.P_N = np.ascontiguousarray(P_N, dtype=float).ravel()
        self.weights = nlp.spec.weight_vector(self.P_N.reshape(nlp.spec.nx, nlp.spec.nx))
        self.problem = compile_problem(nlp, cache_dir=cache_dir, name=name)
        self.scale = np.ones(nlp.n_var)
        self._box = None
        opts = {k: {**v, **(options or {}).get(k, {})} for k, v in DEFAULTS.items()}
        # tol: stationarity of the (scaled) problem; constraint violation at most 1e-3 (the
        # keep-outs carry a 0.01 margin)
        alm = {"tolerance": tol, "dual_tolerance": min(tol, 1e-3), **opts["alm"]}
        if max_iter is not None:
            alm["max_iter"] = int(max_iter)
        if max_time is not None:   # the wall-clock guard (realtime.py): the ALM's and every inner solve's
            alm["max_time"] = datetime.timedelta(seconds=float(max_time))
            opts["panoc"] = {**opts["panoc"], "max_time": datetime.timedelta(seconds=float(max_time))}
        self.options = {**opts, "alm": alm}
        self.solver = alpaqa.ALMSolver(alpaqa.ALMParams(**alm),
                                       alpaqa.PANOCSolver(alpaqa.PANOCParams(**opts["panoc"]),
                                                          alpaqa.LBFGSDirection({"memory": opts["lbfgs"]["memory"]})))
        self._stats: dict = {}

    def with_terminal_weight(self, P_N: np.ndarray) -> "PanocSolver":
        """The same compiled problem and settings with another terminal weight (no compile)."""
        other = object.__new__(PanocSolver)
        other.__dict__.update(self.__dict__)
        other.P_N = np.ascontiguousarray(P_N, dtype=float).ravel()
        other.weights = self.nlp.spec.weight_vector(other.P_N.reshape(self.nlp.spec.nx, self.nlp.spec.nx))
        other._stats = {}
        other.problem = self.problem
        return other

    def __call__(self, *, x0, p, lam_g0=None, **_bounds) -> dict:
        """Solve from ``x0`` with parameter ``p`` (the NLP's, without the weights) and multipliers ``lam_g0``.
        The bounds are the compiled ones (the keyword arguments are accepted for nlpsol parity)."""
        import alpaqa

        self.problem.param = np.concatenate([np.asarray(p, float).ravel(), self.weights, self.scale])
        if self._box is not None:       # the compiled problem is shared by every terminal weight
            self.problem.variable_bounds = self._box
        y0 = None if lam_g0 is None else np.asarray(lam_g0, float).ravel()
        start = time.perf_counter()
        z, y, stats = self.solver(self.problem, x=np.asarray(x0, float).ravel() / self.scale, y=y0,
                                  asynchronous=False)
        x = z * self.scale
        elapsed = time.perf_counter() - start
        status = stats["status"]
        self._stats = {"success": status == alpaqa.SolverStatus.Converged,
                       "return_status": str(status).split(".")[-1],
                       "iter_count": int(stats["inner"]["iterations"]),
                       "outer_iterations": int(stats["outer_iterations"]),
                       "epsilon": float(stats["ε"]), "delta": float(stats["δ"]), "t_wall_total": elapsed}
        g = np.asarray(self.problem.eval_constraints(z)).ravel()
        return {"x": x, "g": g, "lam_g": np.asarray(y).ravel(), "lam_x": np.zeros(x.size),
                "f": float(self.problem.eval_objective(z))}

    def set_scaling(self, scale: np.ndarray) -> None:
        """Variable scaling w = scale * z (positive); the box is rescaled to match."""
        import alpaqa

        scale = np.asarray(scale, float).ravel()
        if scale.shape != (self.nlp.n_var,) or not np.all(np.isfinite(scale) & (scale > 0)):
            raise InputError("scale", scale.shape, f"need {self.nlp.n_var} positive finite numbers")
        self.scale = scale
        self._box = alpaqa.Box(lower=self.nlp.lbx / scale, upper=self.nlp.ubx / scale)

    def stats(self) -> dict:
        return dict(self._stats)


def compile_problem(nlp: Nlp, *, cache_dir=None, name: str = "nmpc_panoc"):
    """alpaqa's compiled problem for ``nlp`` with the weights [P_N, Q, R] and the scaling as
    trailing parameters (cached on disk)."""
    import alpaqa

    from ..model import codegen

    if codegen.is_compiled(nlp.spec.step):
        raise InputError("step", "casadi.external", "the alpaqa problem is compiled whole: give it the "
                         "interpreted (SX) step Function, not a compiled one")
    if nlp.terminal_cost is None:
        raise InputError("nlp", nlp.kind, "needs the cost with a symbolic terminal weight (single_shooting)")
    w, p = nlp.nlp["x"], nlp.nlp["p"]
    f, weights = nlp.terminal_cost
    # variables scaled, w = D z, with D (a parameter) from the Gauss-Newton Hessian's diagonal:
    # PANOC is a first-order method and the inputs' curvatures differ by 1000x (forces vs joint torques)
    z, D = ca.MX.sym("z", w.numel()), ca.MX.sym("D", w.numel())
    fg = ca.Function("fg", [w, p, weights], [f, nlp.nlp["g"]])
    f_z, g_z = fg(D * z, p, weights)
    desc = (alpaqa.minimize(f_z, z)
            .subject_to_box((nlp.lbx, nlp.ubx))
            .subject_to(g_z, (nlp.lbg, nlp.ubg))
            .with_param(ca.vertcat(p, weights, D), np.zeros(nlp.spec.n_param + weights.numel() + w.numel()))
            .with_name(name))
    folder = alpaqa_cache_dir(cache_dir)
    folder.mkdir(parents=True, exist_ok=True)
    start = time.perf_counter()
    # alpaqa's cache index is not safe for concurrent writers (Ray sweep workers, parallel test
    # runs): two compiles at once left an entry pointing at another problem's library
    with FileLock(str(folder / ".compile.lock")), _env("ALPAQA_CACHE_DIR", str(folder)), _quiet_stdout():
        log.info("alpaqa: compiling or loading %s in %s (a first compile: ~40-80 s for the Astrobee + arm, once per "
                 "horizon / keep-out slot count; seconds for small models)", name, folder)
        problem = desc.compile(sym=ca.MX.sym)
    _check_loaded(problem, w.numel(), int(nlp.nlp["g"].numel()), folder, name)
    log.info("alpaqa: %s ready in %.2f s", name, time.perf_counter() - start)
    return problem


def _check_loaded(problem, n: int, m: int, folder: Path, name: str) -> None:
    """A cached problem of another size (a corrupted cache entry) is an error naming the folder,
    not a shape error at the first solve."""
    got = (int(problem.num_variables), int(problem.num_constraints))
    if got != (n, m):
        raise SolverError(f"alpaqa's compile cache {folder} returned {name} with {got[0]} variables and {got[1]} "
                          f"constraints, expected {n} and {m} (a corrupted cache entry): delete that folder "
                          "(or set OMPL_LQR_CACHE to a fresh one) and run again")


def alpaqa_cache_dir(cache_dir=None) -> Path:
    from ..model import codegen

    return Path(cache_dir) / "alpaqa" if cache_dir is not None else codegen.cache_root() / "alpaqa"


@contextlib.contextmanager
def _quiet_stdout():
    """CMake / Ninja progress (child processes writing to fd 1) and alpaqa's "-- Loading" print
    go to a temporary file instead of the user's terminal; it is logged at debug level."""
    import sys
    import tempfile

    sys.stdout.flush()
    saved = os.dup(1)
    with tempfile.TemporaryFile(mode="w+") as sink:
        os.dup2(sink.fileno(), 1)
        try:
            with contextlib.redirect_stdout(io.StringIO()):
                yield
        finally:
            sys.stdout.flush()
            os.dup2(saved, 1)
            os.close(saved)
            sink.seek(0)
            log.debug("alpaqa build output:\n%s", sink.read()[-4000:])


@contextlib.contextmanager
def _env(key: str, value: str):
    old = os.environ.get(key)
    os.environ[key] = value
    try:
        yield
    finally:
        if old is None:
            os.environ.pop(key, None)
        else:
            os.environ[key] = old
