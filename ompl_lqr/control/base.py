"""The controller interface, the pieces controllers are composed of, and the registry by name.

A controller tracks a reference :class:`~ompl_lqr.trajectory.Trajectory` at a fixed step ``dt``:

    ctrl = make_controller("ltv-mpc", robot, dt=0.1, keepouts=scene.keepouts)
    ctrl.reset(reference, x0)
    u, info = ctrl.step(t, x)          # info: StepInfo (solve time, iterations, status, margins)

Controllers are not subclassed per problem: a problem is a :class:`TrackingProblem` made of small
objects (the discrete model, :class:`TrackingWeights`, :class:`InputBox`, the keep-out constraints
:class:`~ompl_lqr.control.constraints.EllipsoidConstraints`), built from common settings by
:func:`tracking_problem`. Every controller accepts these settings:

  ``dt`` (0.1 s), ``weights`` (TrackingWeights or dict of its fields), ``limits``
  (ActuatorLimits, default ``robot.limits``; ``None`` means unlimited), ``keepouts`` (an
  EllipsoidSet on the base position, or a scene's ``KeepOuts`` whose ``as_ellipsoids()`` is used, or
  ready EllipsoidConstraints; default none), ``linearization`` ("series" | "rk4" | "zoh", default
  "series").

Registering a controller (in its own module, e.g. ``ompl_lqr/control/nmpc.py``)::

    @register_controller("nmpc", "nmpc-ms")
    class NonlinearMPC(Controller):
        def __init__(self, robot, **settings): ...

Names not yet registered trigger a lazy import of the modules in :data:`LAZY_MODULES`.
"""
from __future__ import annotations

import importlib
from abc import ABC, abstractmethod
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from ..validation import as_array, check_symmetric_psd
from ..model.discretize import DiscreteModel
from ..errors import InputError
from ..model.limits import ActuatorLimits
from .constraints import EllipsoidConstraints

STATUSES = ("ok", "fallback", "failed", "timeout")


@dataclass
class StepInfo:
    """What one controller step reports (logged per step by the simulator).

    ``status``: "ok" (solved), "fallback" (the solver failed and a safe backup input was used),
    "failed" (no usable input; the caller must substitute one), "timeout" (time limit hit; the
    best iterate or a backup was used). ``constraints`` holds named scalar margins, e.g.
    ``min_keepout`` = min over obstacles and predicted stages of (p-c)'P(p-c) - 1 (>= 0 is free).
    ``flags`` are short machine-readable tags ("saturated", "qp_infeasible", "exception", ...).
    ``planned_inputs``: an MPC's inputs for this step and the next ones (the simulator flies the
    next of them when a later step misses its deadline).
    """

    solve_time: float = 0.0
    iterations: int = 0
    status: str = "ok"
    constraints: dict = field(default_factory=dict)
    flags: list = field(default_factory=list)
    message: str = ""
    predicted_states: np.ndarray | None = None
    timings: dict = field(default_factory=dict)   # named parts of solve_time [s], e.g. prepare, qp
    planned_inputs: np.ndarray | None = None      # (M, nu) the plan's inputs from this step on (MPCs)

    def __post_init__(self):
        if self.status not in STATUSES:
            raise InputError("status", self.status, f"must be one of {STATUSES}")


class Controller(ABC):
    """Tracks a reference trajectory: ``reset`` once per reference, then ``step`` every ``dt``."""

    name: str = "controller"
    dt: float = 0.1

    @abstractmethod
    def reset(self, reference, x0) -> None:
        """Prepare for a new reference :class:`Trajectory` starting from state ``x0``."""

    @abstractmethod
    def step(self, t: float, x) -> tuple[np.ndarray, StepInfo]:
        """The input to hold over [t, t + dt) given the (measured) state ``x`` at time ``t``."""


# ---------------------------------------------------------------------------- problem pieces
@dataclass(frozen=True)
class TrackingWeights:
    """Quadratic tracking weights on the state and input errors (diagonal or full matrices)."""

    Q: np.ndarray
    R: np.ndarray
    QN: np.ndarray | None = None   # terminal weight; None: the DARE solution about the reference's end

    def __post_init__(self):
        Q = _as_weight(self.Q, "weights.Q")
        R = _as_weight(self.R, "weights.R")
        check_symmetric_psd(Q, "weights.Q")
        check_symmetric_psd(R, "weights.R", strict=True)
        object.__setattr__(self, "Q", Q)
        object.__setattr__(self, "R", R)
        if self.QN is not None:
            QN = _as_weight(self.QN, "weights.QN")
            if QN.shape != Q.shape:
                raise InputError("weights.QN", QN.shape, f"must match Q's shape {Q.shape}")
            object.__setattr__(self, "QN", check_symmetric_psd(QN, "weights.QN"))

    @classmethod
    def for_robot(cls, robot, *, position=50.0, attitude=50.0, joints=20.0, velocity=5.0,
                  rates=5.0, joint_rates=2.0, force=1.0, torque=5.0, joint_torque=5.0) -> "TrackingWeights":
        """Diagonal weights by state/input group of a free-flyer layout (defaults tuned on the Astrobee)."""
        lay = robot.layout
        q = np.zeros(robot.nx)
        for sl, w in ((lay.position, position), (lay.attitude, attitude), (lay.joints, joints),
                      (lay.linear_velocity, velocity), (lay.attitude_rate, rates), (lay.joint_rates, joint_rates)):
            q[sl] = w
        r = np.concatenate([np.full(3, force), np.full(3, torque), np.full(lay.n_joints, joint_torque)])
        return cls(np.diag(q), np.diag(r))

    @classmethod
    def default(cls, system) -> "TrackingWeights":
        """Free-flyer weights for a robot, identity-ish for any other system."""
        if hasattr(system, "layout"):
            return cls.for_robot(system)
        return cls(np.eye(system.nx) * 10.0, np.eye(system.nu) * 0.1)


@dataclass(frozen=True)
class InputBox:
    """lower <= u <= upper (inf where unlimited)."""

    lower: np.ndarray
    upper: np.ndarray

    @classmethod
    def from_limits(cls, limits: ActuatorLimits | None, nu: int) -> "InputBox":
        if limits is None:
            limits = ActuatorLimits.unlimited(nu)
        if limits.size != nu:
            raise InputError("limits", limits.size, f"need {nu} input bounds")
        return cls(limits.lower.copy(), limits.upper.copy())

    @property
    def bounded(self) -> bool:
        return bool(np.any(np.isfinite(self.lower)) or np.any(np.isfinite(self.upper)))

    def clip(self, u: np.ndarray) -> np.ndarray:
        return np.clip(u, self.lower, self.upper)

    def contains(self, u: np.ndarray, tol: float = 1e-7) -> bool:
        return bool(np.all(u >= self.lower - tol) and np.all(u <= self.upper + tol))


@dataclass
class TrackingProblem:
    """What every tracking controller is built from."""

    system: object
    model: DiscreteModel
    weights: TrackingWeights
    inputs: InputBox
    keepouts: EllipsoidConstraints

    @property
    def dt(self) -> float:
        return self.model.h

    @property
    def nx(self) -> int:
        return self.model.nx

    @property
    def nu(self) -> int:
        return self.model.nu

    def terminal_lqr(self, x_end: np.ndarray, u_end: np.ndarray):
        """Infinite-horizon LQR about the reference's end: its S is the terminal weight, K the gain
        used past the end of the reference."""
        from ..lqr import dlqr

        A, B = self.model.jacobians(x_end, u_end)
        return dlqr(A, B, self.weights.Q, self.weights.R)


_UNSET = object()


def tracking_problem(system, *, dt: float = 0.1, weights=None, limits=_UNSET, keepouts=None,
                     linearization: str = "series", keepout_position: slice = slice(0, 3)) -> TrackingProblem:
    """Build the shared pieces from the common settings (see the module docstring)."""
    model = DiscreteModel(system, dt, method=linearization)
    if weights is None:
        weights = TrackingWeights.default(system)
    elif isinstance(weights, dict):
        base = TrackingWeights.default(system)
        weights = TrackingWeights(weights.get("Q", base.Q), weights.get("R", base.R), weights.get("QN"))
    elif not isinstance(weights, TrackingWeights):
        raise InputError("weights", weights, "expected TrackingWeights or a dict with Q, R, QN")
    if weights.Q.shape != (system.nx, system.nx) or weights.R.shape != (system.nu, system.nu):
        raise InputError("weights", (weights.Q.shape, weights.R.shape),
                         f"need Q {system.nx}x{system.nx} and R {system.nu}x{system.nu}")
    if limits is _UNSET:
        limits = getattr(system, "limits", None)
    inputs = InputBox.from_limits(limits, system.nu)
    if isinstance(keepouts, EllipsoidConstraints):
        keep = keepouts
    else:
        if hasattr(keepouts, "as_ellipsoids"):   # a scene's combined checker: meshes as enclosing ellipsoids
            keepouts = keepouts.as_ellipsoids()
        keep = EllipsoidConstraints(keepouts, keepout_position)
    return TrackingProblem(system, model, weights, inputs, keep)


def _as_weight(value, field: str) -> np.ndarray:
    arr = as_array(value, field)
    if arr.ndim == 1:
        arr = np.diag(arr)
    if arr.ndim != 2 or arr.shape[0] != arr.shape[1]:
        raise InputError(field, arr.shape, "expected a square matrix or a vector of diagonal weights")
    return arr


# ---------------------------------------------------------------------------- registry
_REGISTRY: dict[str, Callable] = {}
# Modules imported on demand when a name is not registered yet (each registers its own names).
LAZY_MODULES = ("ompl_lqr.control.lqr_tracking", "ompl_lqr.control.ltv_mpc", "ompl_lqr.control.nmpc")


def register_controller(*names: str):
    """Class decorator: make the controller constructible by ``make_controller(name, robot, ...)``.

    The class (or factory) is called as ``factory(robot, **settings)``.
    """
    if not names:
        raise InputError("names", names, "give at least one controller name")

    def decorate(factory):
        for n in names:
            _REGISTRY[n] = factory
        return factory

    return decorate


def _load_lazy_modules() -> dict[str, str]:
    """Import every lazy module; return the ones that failed with the reason (for error messages)."""
    failed = {}
    for mod in LAZY_MODULES:
        try:
            importlib.import_module(mod)
        except Exception as exc:  # a broken module (or a missing dependency) must not hide the working controllers
            failed[mod] = f"{type(exc).__name__}: {exc}"
    return failed


def available_controllers() -> list[str]:
    """Names that :func:`make_controller` accepts."""
    _load_lazy_modules()
    return sorted(_REGISTRY)


def make_controller(name: str, robot, **settings) -> Controller:
    """Build the controller registered as ``name`` for ``robot`` (any System) with ``settings``."""
    if name not in _REGISTRY:
        failed = _load_lazy_modules()
        if name not in _REGISTRY:
            why = "; ".join(f"{m}: {r}" for m, r in failed.items())
            raise InputError("controller", name, f"unknown controller; available: {', '.join(sorted(_REGISTRY))}"
                             + (f" (not loaded: {why})" if why else ""))
    return _REGISTRY[name](robot, **settings)
