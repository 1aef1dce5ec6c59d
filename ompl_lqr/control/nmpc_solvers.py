"""The nonlinear MPC's solver back-ends: one small object per solver, chosen by name.

A back-end owns what is specific to its solver: its default tolerance and options, the NLP
formulations it takes (``"ss"`` single / ``"ms"`` multiple shooting, :mod:`.ocp`), the derivative
order a compiled step must carry for it, whether the step may carry model parameters (the payload),
and :meth:`SolverBackend.build`, which turns an :class:`~.ocp.Nlp` and a terminal weight into a
solver called like a CasADi ``nlpsol`` (``S(x0=, p=, lbx=, ubx=, lbg=, ubg=, lam_g0=, lam_x0=)`` ->
dict with x, g, lam_g, lam_x, f; ``S.stats()``). :class:`~.nmpc.NonlinearMPC` composes one.

==================  =============  ==============================================================
name                formulation    solver
==================  =============  ==============================================================
``alpaqa``          ss             PANOC + ALM on alpaqa's compiled problem (:mod:`.panoc`)
``alpaqa-plugin``   ss             the same through CasADi's ``alpaqa`` plugin
``ipopt``           ss, ms         ipopt (ms: with the Gauss-Newton Hessian)
``sqp``             ms             sqpmethod + HPIPM, constant Gauss-Newton Hessian
``rti``             ms             one Gauss-Newton step by hand (:mod:`.rti`), HPIPM
``rti-sqpmethod``   ms             one sqpmethod iteration (max_iter 1)
``fatrop``          ms             fatrop (structure detection)
==================  =============  ==============================================================
"""
from __future__ import annotations

import copy
import dataclasses
import logging
import subprocess
import time
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from ..errors import InputError
from .ocp import Nlp, gauss_newton_hessian

log = logging.getLogger(__name__)

_QUIET = {"print_time": False, "record_time": True}


@dataclass(frozen=True)
class SolverSettings:
    """What the controller's settings say about its solver: ``tol`` (None: the back-end's
    default), ``max_iter``, ``max_time`` [s], ``options`` (merged over the back-end's own),
    ``scaling`` (PANOC's Gauss-Newton variable scaling), ``label`` (the controller name, for the
    CasADi solver's name), ``cache_dir`` and ``problem_name`` (alpaqa's compiled problem)."""

    tol: float | None = None
    max_iter: int | None = None
    max_time: float | None = None
    options: dict = field(default_factory=dict)
    scaling: bool = True
    label: str = "nmpc"
    cache_dir: object = None
    problem_name: str = "nmpc_system"


class BackendUnavailable(RuntimeError):
    """A back-end could not build its solver (no CMake, a failed compile): use its ``fallback``."""


class SolverBackend:
    """The interface (and defaults) of a back-end; ``tol`` is the resolved tolerance."""

    name = ""
    formulations: tuple[str, ...] = ("ss", "ms")
    formulation_error = ""
    default_tol = 1e-6
    model_parameters = False    # takes a step (x, u, theta): the payload a parameter
    payload_for_robots = False  # a robot's payload is a parameter by default
    compiles_problem = False    # compiles the whole problem itself (the step stays interpreted)
    one_iteration = False       # one SQP iteration per step: its iterate is the answer
    fallback: str | None = None

    def __init__(self, settings: SolverSettings):
        self.settings = settings
        self.tol = float(settings.tol if settings.tol is not None else self.default_tol)

    def usable(self, compiled) -> bool:
        """Whether this back-end can run with the step's ``compiled`` setting here."""
        return True

    def step_order(self, formulation: str) -> int:
        """The derivative order a compiled step must carry (1: the Jacobian only)."""
        return 2

    def fallback_backend(self) -> "SolverBackend":
        """The :attr:`fallback` back-end with the same settings and tolerance."""
        if self.fallback is None:
            raise BackendUnavailable(f"{self.name} has no fallback solver")
        return SOLVERS[self.fallback](dataclasses.replace(self.settings, tol=self.tol))

    def reset(self) -> None:
        """Forget what was built for another keep-out slot count."""

    def build(self, nlp: Nlp, P_N: np.ndarray, scaling_point=None):
        """(the NLP the solver solves, the solver) for ``nlp`` with terminal weight ``P_N``;
        ``scaling_point(nlp) -> (w, p)``: a typical point, for back-ends that scale."""
        raise NotImplementedError

    def rescale(self, solver, nlp: Nlp, P_N: np.ndarray, scaling_point) -> None:
        """Re-take a built solver's scaling at a new reference's point (back-ends that scale)."""


# ---------------------------------------------------------------------------- CasADi nlpsol
class _Nlpsol(SolverBackend):
    plugin = ""

    def options(self, nlp: Nlp) -> dict:
        raise NotImplementedError

    def extra_options(self) -> dict:
        """The settings' ``options`` as this solver takes them (merged over :meth:`options`)."""
        return self.settings.options

    def build(self, nlp: Nlp, P_N: np.ndarray, scaling_point=None):
        opts = merge_options(self.options(nlp), self.extra_options())
        start = time.perf_counter()
        S = ca.nlpsol(self.settings.label.replace("-", "_") + "_solver", self.plugin, nlp.nlp, opts)
        log.debug("%s: built %s (%s, %d variables, %d constraints) in %.2f s", self.settings.label, self.plugin,
                  nlp.kind, nlp.n_var, nlp.n_con, time.perf_counter() - start)
        return nlp, S


class AlpaqaPlugin(_Nlpsol):
    name, plugin, default_tol = "alpaqa-plugin", "alpaqa", 1e-3
    formulations, formulation_error = ("ss",), "PANOC takes the single-shooting formulation"
    model_parameters = True

    def options(self, nlp: Nlp) -> dict:
        s = self.settings
        alm = {"tolerance": self.tol, "dual_tolerance": self.tol, "max_iter": s.max_iter or 100}
        if s.max_time is not None:
            alm["max_time"] = float(s.max_time)
        return {**_QUIET, "alpaqa": {"alm": alm, "panoc": {"max_iter": 2000}, "lbfgs": {"memory": 50}}}

    def extra_options(self) -> dict:
        # the compiled PANOC back-end's option groups (alm, panoc, lbfgs) mean the same here: the
        # plugin takes them under "alpaqa" (so the fallback honours the same iteration caps)
        extra = dict(self.settings.options)
        groups = {k: extra.pop(k) for k in ("alm", "panoc", "lbfgs") if k in extra}
        return merge_options(extra, {"alpaqa": groups}) if groups else extra


class Ipopt(_Nlpsol):
    name, plugin, default_tol = "ipopt", "ipopt", 1e-6

    def step_order(self, formulation: str) -> int:
        return 1 if formulation == "ms" else 2      # ms: Gauss-Newton, no second derivatives

    def options(self, nlp: Nlp) -> dict:
        s = self.settings
        opts = {**_QUIET, "ipopt.print_level": 0, "ipopt.sb": "yes", "ipopt.tol": self.tol,
                "ipopt.linear_solver": "mumps", "ipopt.max_iter": s.max_iter or 100,
                "ipopt.acceptable_tol": max(self.tol, 1e-4), "ipopt.acceptable_iter": 3}
        if s.max_time is not None:
            opts["ipopt.max_wall_time"] = float(s.max_time)
        if nlp.kind == "ms":
            opts["hess_lag"] = gauss_newton_hessian(nlp, upper=True)
        return opts


class _MultipleShooting:
    formulations, formulation_error = ("ms",), "HPIPM / fatrop need the multiple-shooting formulation"

    def step_order(self, formulation: str) -> int:
        return 1


class Fatrop(_MultipleShooting, _Nlpsol):
    name, plugin, default_tol = "fatrop", "fatrop", 1e-6

    def step_order(self, formulation: str) -> int:
        # fatrop builds the exact Lagrangian Hessian (CasADi's interface takes no hess_lag): a
        # compiled step with first derivatives only made its set-up fail on the robot
        return 2

    def options(self, nlp: Nlp) -> dict:
        return {**_QUIET, "structure_detection": "auto", "debug": False,
                "equality": [bool(e) for e in (nlp.lbg == nlp.ubg)],
                "fatrop.print_level": 0, "fatrop.tol": self.tol, "fatrop.max_iter": self.settings.max_iter or 200}


class SqpHpipm(_MultipleShooting, _Nlpsol):
    name, plugin, default_tol = "sqp", "sqpmethod", 1e-4
    # speed mode and tol 1e-4 measured 25 % faster than robust / 1e-6, inputs within 1e-6
    hpipm = {"iter_max": 100, "mode": "speed"}

    def options(self, nlp: Nlp) -> dict:
        opts = {**_QUIET, "qpsol": "hpipm", "qpsol_options": {"hpipm": dict(self.hpipm), "error_on_fail": False},
                "hess_lag": gauss_newton_hessian(nlp), "tol_pr": self.tol, "tol_du": self.tol,
                "max_iter": 1 if self.one_iteration else (self.settings.max_iter or 50),
                "print_header": False, "print_iteration": False, "print_status": False}
        if self.one_iteration:
            opts["min_iter"] = 1
        return opts


class RtiSqpmethod(SqpHpipm):
    name, default_tol, one_iteration = "rti-sqpmethod", 1e-6, True
    hpipm = {"iter_max": 20, "mode": "speed"}


# ---------------------------------------------------------------------------- by hand / compiled
class Rti(_MultipleShooting, SolverBackend):
    """:class:`~.rti.RtiSolver`: the whole iteration is one CasADi Function calling the step's jac_F."""

    name, default_tol, one_iteration = "rti", 1e-6, True

    def build(self, nlp: Nlp, P_N: np.ndarray, scaling_point=None):
        from .rti import RtiSolver

        return nlp, RtiSolver(nlp, self.settings.options.get("qpsol_options", {}).get("hpipm"))


class Panoc(SolverBackend):
    """alpaqa's compiled problem (:class:`~.panoc.PanocSolver`), compiled once per back-end: a new
    terminal weight is a parameter; variables scaled by the Gauss-Newton Hessian's diagonal."""

    name, default_tol, fallback = "alpaqa", 1e-2, "alpaqa-plugin"
    formulations, formulation_error = ("ss",), "PANOC takes the single-shooting formulation"
    model_parameters = payload_for_robots = compiles_problem = True

    def __init__(self, settings: SolverSettings):
        super().__init__(settings)
        self.reset()

    def usable(self, compiled) -> bool:
        return _alpaqa_usable(compiled)

    def reset(self) -> None:
        self.compiled_problem = None   # (the NLP, the PanocSolver) of the compiled problem
        self._hess_diag = None

    def build(self, nlp: Nlp, P_N: np.ndarray, scaling_point=None):
        try:
            return self._build(nlp, P_N, scaling_point)
        except (OSError, RuntimeError, subprocess.CalledProcessError) as exc:
            # no CMake/Ninja, a failed build, a broken cache: the plugin solves the same problem
            text = str(exc).strip()
            raise BackendUnavailable(text.splitlines()[0] if text else type(exc).__name__) from exc

    def _build(self, nlp, P_N, scaling_point):
        from .panoc import PanocSolver

        s = self.settings
        if self.compiled_problem is None:
            start = time.perf_counter()
            opts = {k: v for k, v in s.options.items() if k in ("alm", "panoc", "lbfgs")}
            self.compiled_problem = (nlp, PanocSolver(nlp, P_N, tol=self.tol, max_iter=s.max_iter, max_time=s.max_time,
                                              options=opts, cache_dir=s.cache_dir, name=s.problem_name))
            log.debug("%s: alpaqa problem ready in %.2f s", s.label, time.perf_counter() - start)
        nlp0, solver = self.compiled_problem
        S = solver.with_terminal_weight(P_N)
        if s.scaling:
            S.set_scaling(self._gauss_newton_scaling(nlp0, P_N, *scaling_point(nlp0)))
        return nlp0, S

    def rescale(self, solver, nlp: Nlp, P_N: np.ndarray, scaling_point) -> None:
        # the same reference gives the same scaling whichever references came before (a resumed
        # mission flies what a straight one does)
        if self.settings.scaling:
            solver.set_scaling(self._gauss_newton_scaling(nlp, P_N, *scaling_point(nlp)))

    def _gauss_newton_scaling(self, nlp, P_N, w0, par) -> np.ndarray:
        """1 / sqrt(diag) of the Gauss-Newton Hessian of the cost (terminal weight P_N) at the
        point (w0, par): PANOC's variable scaling."""
        if self._hess_diag is None:     # built once per back-end (~2 s for the robot)
            w, p = nlp.nlp["x"], nlp.nlp["p"]
            f, weights = nlp.terminal_cost
            self._hess_diag = ca.Function("gn_diag", [w, p, weights], [ca.diag(ca.hessian(f, w)[0])])
        d = np.asarray(self._hess_diag(w0, par, nlp.spec.weight_vector(P_N))).ravel()
        return 1.0 / np.sqrt(np.maximum(d, 1e-9 * max(d.max(), 1e-12)))


SOLVERS = {cls.name: cls for cls in (Panoc, AlpaqaPlugin, Ipopt, SqpHpipm, Rti, RtiSqpmethod, Fatrop)}


def iteration_count(stats: dict) -> int:
    """The solver's iteration count from its stats (IPOPT / sqpmethod: iter_count; alpaqa: calls of
    grad psi), 0 when it reports none."""
    for key in ("iter_count", "n_call_nlp_grad_psi"):
        if key in stats:
            return int(stats[key])
    return 0


def make_backend(name: str, settings: SolverSettings) -> SolverBackend:
    if name not in SOLVERS:
        raise InputError("solver", name, f"expected one of {sorted(SOLVERS)}")
    return SOLVERS[name](settings)


def merge_options(base: dict, extra: dict | None) -> dict:
    """``extra`` merged into a copy of ``base``, nested dicts key by key."""
    out = copy.deepcopy(base)
    for key, value in (extra or {}).items():
        if isinstance(value, dict) and isinstance(out.get(key), dict):
            out[key] = merge_options(out[key], value)
        else:
            out[key] = copy.deepcopy(value)
    return out


def _alpaqa_usable(compiled) -> bool:
    from ..model import codegen
    from .panoc import available

    return compiled is not False and codegen.find_compiler() is not None and available()
