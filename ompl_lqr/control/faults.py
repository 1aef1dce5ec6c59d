"""Injected faults: what goes wrong on orbit, made to happen on purpose in the simulator.

One small object per kind; :class:`FaultPlan` composes them (the scenario's ``faults:`` section and
``ompl-lqr track``'s flags build one, :mod:`ompl_lqr.mission.scenario`):

* :class:`SolverFaults`: the controller's solver fails (``nan`` result, ``timeout``, ``infeasible``)
  at chosen steps of each flight or at random steps (probability per step, seeded).
  :class:`FaultyController` wraps the controller and on such a step runs the controller's own
  failure path (``step_failed``: the NMPC flies its shifted plan then LQR, the LTV-MPC its previous
  plan then its LQR gain); a controller without one returns no input and the simulator's fallback
  flies.
* :class:`ActuatorDegradation`: from time ``at`` on the plant's force and/or torque limits are
  ``scale`` times the nominal ones (a failing impeller); the controller is not told.
* :class:`ModelMismatch`: the plant's masses x (1 + ``mass``) and rotational inertias x
  (1 + ``inertia``) (:func:`perturbed_robot`); ``payload_known: false``: the controller's model never
  gets the held part's mass.
* :class:`StateNoise`: Gaussian noise (std per state group) on the state the controller sees.
* :class:`Impulses`: impulses [N s] on the base force inputs, each delivered over one control step,
  at given times or periodically.

Times are on the caller's clock plus :attr:`FaultPlan.offset` (the mission sets it to each leg's
start on the mission clock, so a degradation at t = 60 s persists for the rest of the mission).
Every injected fault is flagged in the simulation log: ``injected_<kind>`` on a failed solve,
``actuator_degraded``, ``injected_noise``, ``injected_impulse`` on the steps they affect, and the
plan itself in the log's ``meta["faults"]``.
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import numpy as np

from ..errors import InputError
from .base import Controller, InputBox, StepInfo

SOLVER_FAULTS = ("nan", "timeout", "infeasible")
GROUPS = ("position", "attitude", "joints", "linear_velocity", "attitude_rate", "joint_rates")


@dataclass(frozen=True)
class SolverFaults:
    """Failures of kind ``kind`` at the step indices ``steps`` of each flight, and at each other
    step with probability ``probability`` (drawn from the plan's seeded stream)."""

    kind: str = "nan"
    steps: tuple = ()
    probability: float = 0.0

    def __post_init__(self):
        if self.kind not in SOLVER_FAULTS:
            raise InputError("faults.solver.kind", self.kind, f"must be one of {SOLVER_FAULTS}")
        if not (0.0 <= self.probability <= 1.0):
            raise InputError("faults.solver.probability", self.probability, "must be in [0, 1]")

    @property
    def active(self) -> bool:
        return bool(self.steps) or self.probability > 0


@dataclass(frozen=True)
class ActuatorDegradation:
    """From time ``at`` [s] on, the limits of the ``inputs`` groups ("force", "torque",
    "joint_torque") are ``scale`` times the nominal ones."""

    at: float = 0.0
    scale: float = 0.5
    inputs: tuple = ("force", "torque")

    def __post_init__(self):
        if not (0.0 <= self.scale <= 1.0):
            raise InputError("faults.actuator.scale", self.scale, "must be in [0, 1] (1: no degradation)")
        bad = [g for g in self.inputs if g not in ("force", "torque", "joint_torque")]
        if bad:
            raise InputError("faults.actuator.inputs", bad, "expected force, torque and/or joint_torque")

    def factors(self, layout, nu: int) -> np.ndarray:
        """(nu,) limit factors after the onset (a system without a free-flyer layout: every input)."""
        if layout is None:
            return np.full(nu, self.scale)
        f = np.ones(layout.nu)
        for name, sl in (("force", slice(0, 3)), ("torque", slice(3, 6)), ("joint_torque", slice(6, layout.nu))):
            if name in self.inputs:
                f[sl] = self.scale
        return f


@dataclass(frozen=True)
class ModelMismatch:
    """Plant masses x (1 + mass), rotational inertias x (1 + inertia); ``payload_known``: whether
    the controller's model gets the held part's mass."""

    mass: float = 0.0
    inertia: float = 0.0
    payload_known: bool = True

    def __post_init__(self):
        for name in ("mass", "inertia"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v > -1.0):
                raise InputError(f"faults.mismatch.{name}", v, "a relative error > -1 (e.g. 0.2 for +20 %)")

    @property
    def active(self) -> bool:
        return self.mass != 0 or self.inertia != 0 or not self.payload_known


@dataclass(frozen=True)
class StateNoise:
    """Standard deviations of the noise on each state group of a free flyer (``std`` per group
    name of :data:`GROUPS`), or ``all`` on every state."""

    std: dict = field(default_factory=dict)

    def __post_init__(self):
        for name, v in self.std.items():
            if name not in GROUPS + ("all",):
                raise InputError(f"faults.noise.{name}", v, f"unknown state group; expected {GROUPS} or all")
            if not (np.isfinite(v) and v >= 0):
                raise InputError(f"faults.noise.{name}", v, "a standard deviation must be >= 0")

    @property
    def active(self) -> bool:
        return any(v > 0 for v in self.std.values())

    def vector(self, system) -> np.ndarray:
        out = np.full(system.nx, float(self.std.get("all", 0.0)))
        layout = getattr(system, "layout", None)
        for name, v in self.std.items():
            if name != "all":
                if layout is None:
                    raise InputError(f"faults.noise.{name}", v, "state groups need a robot; use 'all'")
                out[getattr(layout, name)] = v
        return out


@dataclass(frozen=True)
class Impulses:
    """Impulses ``impulse`` [N s] on the force inputs (body frame), each over one control step: at
    the times ``times`` and every ``every`` seconds from ``first`` (0: none)."""

    impulse: tuple = (0.0, 0.0, 0.0)
    times: tuple = ()
    every: float = 0.0
    first: float = 0.0

    def __post_init__(self):
        if len(self.impulse) != 3 or not np.all(np.isfinite(self.impulse)):
            raise InputError("faults.impulse.impulse", self.impulse, "expected 3 finite numbers [N s]")
        if not (self.every >= 0):
            raise InputError("faults.impulse.every", self.every, "must be >= 0 s (0: no repetition)")

    @property
    def active(self) -> bool:
        return bool(np.any(np.asarray(self.impulse) != 0)) and (bool(self.times) or self.every > 0)

    def hits(self, t: float, dt: float) -> bool:
        """Whether an impulse starts in [t, t + dt)."""
        for s in self.times:
            if t - 1e-9 <= s < t + dt - 1e-9:
                return True
        if self.every > 0 and t + dt > self.first:
            n = np.ceil((t - self.first - 1e-9) / self.every)
            start = self.first + max(n, 0) * self.every
            return t - 1e-9 <= start < t + dt - 1e-9
        return False


@dataclass(frozen=True)
class FaultPlan:
    """The faults of one run; ``offset`` is added to the simulator's times, ``seed`` and ``stream``
    (e.g. the mission's leg index) seed the random draws."""

    solver: SolverFaults = SolverFaults()
    actuator: ActuatorDegradation | None = None
    mismatch: ModelMismatch = ModelMismatch()
    noise: StateNoise = StateNoise()
    impulse: Impulses = Impulses()
    seed: int = 0
    offset: float = 0.0
    stream: int = 0

    @property
    def active(self) -> bool:
        return bool(self.solver.active or self.actuator is not None or self.mismatch.active or self.noise.active
                    or self.impulse.active)

    def at(self, offset: float, stream: int) -> "FaultPlan":
        """The same plan for a flight starting at ``offset`` on its clock, with random stream ``stream``."""
        return dataclasses.replace(self, offset=float(offset), stream=int(stream))

    def rng(self, purpose: int) -> np.random.Generator:
        return np.random.default_rng([int(self.seed), int(self.stream), int(purpose)])

    def describe(self) -> dict:
        """What is injected (for the log's meta and the reports)."""
        out = {}
        if self.solver.active:
            out["solver"] = {"kind": self.solver.kind, "steps": list(self.solver.steps),
                             "probability": self.solver.probability}
        if self.actuator is not None:
            out["actuator"] = {"at": self.actuator.at, "scale": self.actuator.scale, "inputs": list(self.actuator.inputs)}
        if self.mismatch.active:
            out["mismatch"] = dataclasses.asdict(self.mismatch)
        if self.noise.active:
            out["noise"] = dict(self.noise.std)
        if self.impulse.active:
            out["impulse"] = {"impulse": list(self.impulse.impulse), "times": list(self.impulse.times),
                              "every": self.impulse.every, "first": self.impulse.first}
        return out

    # ------------------------------------------------------------------ the simulator's hooks
    def limits(self, t: float, box: InputBox, layout) -> tuple[InputBox, bool]:
        """The plant's input box at time ``t`` and whether it is degraded."""
        a = self.actuator
        if a is None or t + self.offset < a.at - 1e-9:
            return box, False
        f = a.factors(layout, box.lower.size)
        return InputBox(box.lower * f, box.upper * f), True

    def force(self, t: float, dt: float, nu: int) -> np.ndarray | None:
        """The impulse's force over [t, t + dt) ((nu,), None when there is none)."""
        if not self.impulse.active or not self.impulse.hits(t + self.offset, dt):
            return None
        f = np.zeros(nu)
        f[:3] = np.asarray(self.impulse.impulse, dtype=float) / dt
        return f

    def wrap(self, controller: Controller) -> Controller:
        """The controller with the solver faults injected (itself when there are none)."""
        return FaultyController(controller, self.solver, self.rng(1)) if self.solver.active else controller


class FaultyController(Controller):
    """``inner`` whose solver fails as :class:`SolverFaults` says (see the module doc). Every other
    attribute is the inner controller's."""

    def __init__(self, inner: Controller, faults: SolverFaults, rng: np.random.Generator):
        self.inner, self.faults, self.rng = inner, faults, rng
        self.dt = inner.dt
        self.name = getattr(inner, "name", type(inner).__name__)
        self.count = 0
        self._steps = {int(s) for s in faults.steps}

    def __getattr__(self, name):
        if name == "inner":
            raise AttributeError(name)
        return getattr(self.inner, name)

    def reset(self, reference, x0) -> None:
        self.inner.reset(reference, x0)
        self.count = 0

    def step(self, t: float, x):
        k = self.count
        self.count += 1
        draw = self.rng.random()             # one draw per step: the stream does not depend on outcomes
        if k not in self._steps and not draw < self.faults.probability:
            return self.inner.step(t, x)
        kind = self.faults.kind
        if hasattr(self.inner, "step_failed"):
            return self.inner.step_failed(t, x, kind)
        # no failure path of its own: no input at all, the simulator's fallback flies
        return None, StepInfo(status="failed", flags=[f"injected_{kind}"], message=f"injected solver fault: {kind}")


def perturbed_robot(robot, mass: float = 0.0, inertia: float = 0.0):
    """A copy of ``robot`` (a RobotModel without payload) whose bodies' masses are x (1 + mass) and
    rotational inertias x (1 + inertia): the plant of a model-mismatch run."""
    import pinocchio as pin

    from ..model.robot import RobotModel

    if robot.payload != 0:
        raise InputError("payload", robot.payload, "copy the robot before it holds a payload")
    model = pin.Model(robot.pin_model)
    for j in range(1, model.njoints):
        I = model.inertias[j]
        model.inertias[j] = pin.Inertia(I.mass * (1.0 + mass), I.lever.copy(), I.inertia * (1.0 + inertia))
    plant = RobotModel(model, name=f"{robot.name}_plant", end_effector=robot.end_effector, limits=robot.limits,
                       collision_radius=robot.collision_radius, urdf=robot.urdf, attitude=robot.attitude_form)
    plant.chart_centre = robot.chart_centre.copy()
    return plant
