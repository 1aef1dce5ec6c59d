"""The scenario's ``faults:`` section (schema; pydantic v2, unknown keys rejected): which faults
:mod:`ompl_lqr.control.faults` injects into every flown leg of the mission. docs/errors.md
describes each kind and the severities the 10-part mission survives.

    faults:
      seed: 0                                     # random faults: per leg, stream = leg index
      solver: {kind: nan, steps: [5], probability: 0.1}
      actuator: {at: 60.0, scale: 0.5, inputs: [force, torque]}   # mission clock [s], for good
      mismatch: {mass: 0.2, inertia: -0.2, payload_known: false}
      noise: {position: 0.005, attitude: 0.005}
      impulse: {impulse: [0.2, 0, 0], times: [12.0], every: 30.0, first: 15.0}
"""
from __future__ import annotations

from typing import Annotated, Literal

from pydantic import Field

from ..scene.schema import NonNegative, Spec, Vec3


class SolverFaultSpec(Spec):
    """The controller's solver fails (``kind``) at the step indices ``steps`` of every flight and
    at random steps with ``probability`` each."""

    kind: Literal["nan", "timeout", "infeasible"] = "nan"
    steps: list[Annotated[int, Field(ge=0)]] = []
    probability: Annotated[float, Field(ge=0, le=1)] = 0.0


class ActuatorFaultSpec(Spec):
    """From mission time ``at`` [s] on, the ``inputs`` limits are ``scale`` x nominal (for good)."""

    at: NonNegative = 0.0
    scale: Annotated[float, Field(ge=0, le=1)] = 0.5
    inputs: list[Literal["force", "torque", "joint_torque"]] = ["force", "torque"]


class MismatchSpec(Spec):
    """Plant masses x (1 + ``mass``), rotational inertias x (1 + ``inertia``); ``payload_known``:
    whether the controller's model gets the carried part's mass."""

    mass: Annotated[float, Field(gt=-1, le=10, allow_inf_nan=False)] = 0.0
    inertia: Annotated[float, Field(gt=-1, le=10, allow_inf_nan=False)] = 0.0
    payload_known: bool = True


class NoiseSpec(Spec):
    """Standard deviations of the state the controller sees, per state group [m, rad, m/s, rad/s]."""

    position: NonNegative = 0.0
    attitude: NonNegative = 0.0
    joints: NonNegative = 0.0
    linear_velocity: NonNegative = 0.0
    attitude_rate: NonNegative = 0.0
    joint_rates: NonNegative = 0.0


class ImpulseSpec(Spec):
    """Impulses ``impulse`` [N s] on the base (body-frame force inputs, each over one control step)
    at mission times ``times`` and every ``every`` s from ``first``."""

    impulse: Vec3 = (0.0, 0.0, 0.0)
    times: list[NonNegative] = []
    every: NonNegative = 0.0
    first: NonNegative = 0.0


class FaultsSpec(Spec):
    """Faults injected into every flown leg (ompl_lqr/control/faults.py); ``seed`` seeds the random
    ones (per leg: the stream is the leg index)."""

    seed: Annotated[int, Field(ge=0)] = 0
    solver: SolverFaultSpec | None = None
    actuator: ActuatorFaultSpec | None = None
    mismatch: MismatchSpec | None = None
    noise: NoiseSpec | None = None
    impulse: ImpulseSpec | None = None

    @classmethod
    def from_dict(cls, doc: dict, source: str = "<faults>") -> "FaultsSpec":
        from pydantic import ValidationError

        from ..yamlfile import validation_error

        try:
            return _Section.model_validate({"faults": doc}).faults
        except ValidationError as exc:      # fields named as in a scenario: faults.solver.kind, ...
            raise validation_error(exc, source) from None

    def plan(self):
        """The :class:`~ompl_lqr.control.faults.FaultPlan` this section describes."""
        from ..control import faults as f

        kw = {"seed": self.seed}
        if self.solver is not None:
            kw["solver"] = f.SolverFaults(self.solver.kind, tuple(self.solver.steps), self.solver.probability)
        if self.actuator is not None:
            kw["actuator"] = f.ActuatorDegradation(self.actuator.at, self.actuator.scale, tuple(self.actuator.inputs))
        if self.mismatch is not None:
            kw["mismatch"] = f.ModelMismatch(self.mismatch.mass, self.mismatch.inertia, self.mismatch.payload_known)
        if self.noise is not None:
            kw["noise"] = f.StateNoise({k: v for k, v in self.noise.model_dump().items() if v > 0})
        if self.impulse is not None:
            kw["impulse"] = f.Impulses(tuple(self.impulse.impulse), tuple(self.impulse.times), self.impulse.every,
                                       self.impulse.first)
        return f.FaultPlan(**kw)


class _Section(Spec):
    """``faults:`` as a scenario holds it (for error messages with the full dotted path)."""

    faults: FaultsSpec
