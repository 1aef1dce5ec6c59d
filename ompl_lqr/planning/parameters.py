"""LQR-RRT*'s parameters as data: one table, in the spirit of OMPL's ``declareParam``.

Each :class:`Parameter` row (name, kind, range, default, help, section) is the one definition of a
tunable. ``section`` says who owns it: ``"planner"`` (an :class:`~.planner.LQRRRTstar` attribute)
or ``"space"`` (an :class:`~.space.LQRSpace` setting; a planner file's ``space:`` section). The
table generates:

* the validation (:meth:`Parameter.check`): a bad value, including a wrong type, is an
  :class:`~ompl_lqr.errors.InputError` naming the parameter and the value;
* the planner's validated attributes (:func:`declare`, used by ``LQRRRTstar``) and the space's
  settings check (``LQRSpace``);
* the registry's YAML mapping (:func:`split`: which keys go to the planner, which to the space);
* ``LQRRRTstar.parameters()`` (every row, read back from the planner and its space);
* the parameter list of docs/planning.md (:func:`markdown_table`; a test keeps the two equal).

(OMPL 2.0.1's ``params()`` cannot be declared from Python, so this table is the uniform surface.)
"""
from __future__ import annotations

import math
import numbers
from dataclasses import dataclass

import numpy as np

from ..errors import InputError

KINDS = ("float", "int", "bool", "choice", "weights")
SECTIONS = ("planner", "space")
METRICS = ("sample", "attitude_grid", "goal")
STEER_MODELS = ("linear", "nonlinear", "fixed_time")


@dataclass(frozen=True)
class Parameter:
    """One tunable. ``low``/``high``: the range (``open_low``/``open_high``: bound excluded);
    ``none``: what ``None`` means when it is allowed (None: not allowed); ``choices``: the
    values of a ``choice``. ``weights`` (Q, R) are checked here for form only, the owner checks
    their size and definiteness."""

    name: str
    kind: str
    default: object
    help: str
    section: str = "planner"
    low: float | None = None
    high: float | None = None
    open_low: bool = False
    open_high: bool = False
    none: str | None = None
    choices: tuple = ()

    def check(self, value):
        """``value`` validated and normalised (float, int, bool, a choice), else InputError."""
        if value is None:
            if self.none is None:
                raise InputError(self.name, value, f"must be {self.describe()}")
            return None
        if self.kind == "bool":
            if not isinstance(value, (bool, np.bool_)):
                raise InputError(self.name, value, "must be true or false")
            return bool(value)
        if self.kind == "choice":
            if not isinstance(value, str) or value not in self.choices:
                raise InputError(self.name, value, f"must be one of {self.choices}")
            return value
        if self.kind == "weights":
            try:
                np.asarray(value, dtype=float)
            except (TypeError, ValueError):
                raise InputError(self.name, value, "must be a number, a list of diagonal weights or a matrix") from None
            return value
        return self._check_number(value)

    def _check_number(self, given):
        if isinstance(given, (bool, np.bool_)) or not isinstance(given, numbers.Real):
            raise InputError(self.name, given, f"must be {self.describe()}")
        if not math.isfinite(float(given)):
            raise InputError(self.name, given, f"must be finite: {self.describe()}")
        if self.kind == "int" and float(given) != int(given):
            raise InputError(self.name, given, f"must be an integer: {self.describe()}")
        value = int(given) if self.kind == "int" else float(given)
        below = self.low is not None and (value <= self.low if self.open_low else value < self.low)
        above = self.high is not None and (value >= self.high if self.open_high else value > self.high)
        if below or above:
            raise InputError(self.name, given, f"must be {self.describe()}")
        return value

    def range_text(self) -> str:
        """The allowed values, e.g. ``[0, 1]``, ``> 0``, ``>= 1``, ``sample | goal``."""
        if self.kind == "bool":
            return "true / false"
        if self.kind == "choice":
            return " \\| ".join(self.choices)
        if self.kind == "weights":
            return "number, diagonal list or matrix"
        lo = None if self.low is None else _number(self.low)
        hi = None if self.high is None else _number(self.high)
        if lo is not None and hi is not None:
            return f"{'(' if self.open_low else '['}{lo}, {hi}{')' if self.open_high else ']'}"
        if lo is not None:
            return f"{'>' if self.open_low else '>='} {lo}"
        if hi is not None:
            return f"{'<' if self.open_high else '<='} {hi}"
        return "any"

    def describe(self) -> str:
        """The range as words, for error messages."""
        kind = {"float": "a number", "int": "an integer"}.get(self.kind, self.kind)
        text = f"{kind} {self.range_text()}" if self.kind in ("float", "int") else self.range_text()
        return text + (f" (or null: {self.none})" if self.none is not None else "")


def _number(x: float) -> str:
    return str(int(x)) if float(x).is_integer() else repr(float(x))


_HELP_TURN = ("share of samples taking the start->goal attitude interpolated at their progress along the "
              "leg (used when the turn exceeds attitude_band)")

PARAMETERS: tuple[Parameter, ...] = (
    Parameter("goal_bias", "float", 0.05, "probability of sampling the goal", low=0.0, high=1.0),
    Parameter("gamma", "float", None, "near radius constant in the LQR metric: near = V <= gamma (log n / n)^(1/n_x)",
              low=0.0, open_low=True, none="the k-nearest rule"),
    Parameter("k_nearest", "int", None, "fixed number of near nodes (when gamma is null)", low=1,
              none="k = ceil(e (1 + 1/n_x) log n)"),
    Parameter("max_near", "int", 30, "cap on the near set", low=1),
    Parameter("max_candidates", "int", 10, "near nodes (best estimate first) actually steered in choose-parent "
              "and rewire", low=1),
    Parameter("ancestors", "int", 0, "choose-parent also steers from the ancestors of the near nodes, up to this "
              "many generations (Quick-RRT*; 0: the near nodes only)", low=0),
    Parameter("seed", "int", 0, "numpy sampling seed (the sampler restarts from it at clear())", low=0),
    Parameter("stop_on_first", "bool", False, "return at the first exact solution instead of improving until "
              "the termination condition"),
    Parameter("attitude_band", "float", 0.3, "rad: sampled attitudes within this of the start/goal attitudes",
              low=0.0, open_low=True, none="the bounds"),
    Parameter("sample_rates", "bool", False, "sample velocities too (false: rest targets, equilibria an LQR "
              "steer can reach)"),
    Parameter("connect_goal", "bool", True, "try a direct steer to the goal from every new node"),
    Parameter("verify_nonlinear", "bool", True, "with linear steering: fly every reported solution on the "
              "nonlinear model and drop the colliding ones"),
    Parameter("interpolated_attitude", "float", 0.5, _HELP_TURN, low=0.0, high=1.0),
    Parameter("max_attitude_step", "float", None, "rad: the largest turn of one extension (the linear edge "
              "model holds for small turns)", low=0.0, open_low=True, none="no cap"),
    Parameter("corridor_bias", "float", 0.0, "share of samples drawn near the centred corridor (planning/guide.py; "
              "0 with corridor_seed false: no corridor is searched)", low=0.0, high=1.0),
    Parameter("corridor_seed", "bool", False, "seed the tree with a chain of rest-to-rest LQR steers along the "
              "centred corridor (a first solution through narrow passages)"),
    Parameter("corridor_step", "float", 0.25, "m: waypoint spacing of the centred corridor", low=0.0,
              open_low=True),
    Parameter("corridor_spread", "float", None, "m: standard deviation of corridor samples", low=0.0,
              open_low=True, none="half the local clearance"),
    Parameter("corridor_iterations", "int", 4000, "RRT-Connect iterations of the corridor search", low=1),
    Parameter("dt", "float", 0.1, "s: RK4 step and LQR discretisation", section="space", low=0.0, open_low=True),
    Parameter("steer_steps", "int", 30, "step budget of one extension", section="space", low=1),
    Parameter("Q", "weights", None, "LQR weights on the planned states", section="space", none="identity"),
    Parameter("R", "weights", None, "LQR weights on the planned inputs", section="space", none="identity"),
    Parameter("reach_tolerance", "float", 1e-2, "a steer has reached its target when V_target(x) <= this x "
              "V_target(x_from)", section="space", low=0.0, high=1.0, open_low=True, open_high=True),
    Parameter("metric", "choice", "attitude_grid", "where the LQR metric is linearised: at the sample, at the "
              "sample's attitude cell at rest, or at the goal", section="space", choices=METRICS),
    Parameter("attitude_bin", "float", 0.25, "rad: attitude_grid cell size", section="space", low=0.0,
              open_low=True),
    Parameter("steer_model", "choice", "linear", "linear: batched closed loop (the hot path); nonlinear: "
              "clipped RK4 rollout; fixed_time: fixed-final-state LQR steer at the best horizon (targets may "
              "move; planning/fixed_time_steer.py)", section="space", choices=STEER_MODELS),
    Parameter("connect_steps", "int", None, "step budget of connections (choose-parent, rewire, goal)",
              section="space", low=1, none="4 x steer_steps"),
)
BY_NAME = {p.name: p for p in PARAMETERS}


def names(section: str) -> tuple[str, ...]:
    """The parameter names of ``section`` ("planner" or "space"), in table order."""
    if section not in SECTIONS:
        raise InputError("section", section, f"must be one of {SECTIONS}")
    return tuple(p.name for p in PARAMETERS if p.section == section)


def defaults(section: str) -> dict:
    return {name: BY_NAME[name].default for name in names(section)}


def check(section: str, values: dict, owner: str) -> dict:
    """``values`` validated against ``section``'s rows: an unknown key is an InputError that says
    where it belongs (``owner`` names the section in the message)."""
    out = {}
    for key, value in values.items():
        p = BY_NAME.get(key)
        if p is None:
            raise InputError(key, value, f"not {owner}; known: {', '.join(names(section))}")
        if p.section != section:
            where = ("an LQRSpace setting (a planner file's space: section)" if p.section == "space"
                     else "an LQR-RRT* parameter (a planner file's params: section)")
            raise InputError(key, value, f"not {owner}: it is {where}")
        out[key] = p.check(value)
    return out


def split(values: dict) -> tuple[dict, dict]:
    """(planner parameters, space settings) of a mixed mapping; an unknown key is an InputError."""
    planner, space = {}, {}
    for key, value in values.items():
        p = BY_NAME.get(key)
        if p is None:
            raise InputError(key, value, f"not an LQR-RRT* parameter; known: {', '.join(BY_NAME)}")
        (planner if p.section == "planner" else space)[key] = value
    return planner, space


class Declared:
    """A validated attribute generated from a :class:`Parameter` (the planner's properties). After
    a set, the owner's ``_parameter_set(name)`` hook runs when it has one (the seed restarts the
    sampler)."""

    def __init__(self, param: Parameter):
        self.param = param
        self.slot = "_param_" + param.name
        self.__doc__ = f"{param.help} ({param.describe()}; default {param.default!r})"

    def __get__(self, instance, owner=None):
        if instance is None:
            return self
        return instance.__dict__[self.slot]

    def __set__(self, instance, value) -> None:
        instance.__dict__[self.slot] = self.param.check(value)
        hook = getattr(instance, "_parameter_set", None)
        if hook is not None:
            hook(self.param.name)


def declare(cls, section: str = "planner"):
    """Class decorator: one :class:`Declared` attribute per row of ``section``."""
    for name in names(section):
        setattr(cls, name, Declared(BY_NAME[name]))
    return cls


def markdown_table() -> str:
    """The table as markdown (docs/planning.md holds this text between its parameter markers)."""
    rows = ["| name | section | type | range | default | meaning |", "|---|---|---|---|---|---|"]
    for p in PARAMETERS:
        default = "null" if p.default is None else str(p.default).lower() if p.kind == "bool" else str(p.default)
        meaning = p.help + (f"; null: {p.none}" if p.none is not None else "")
        rows.append(f"| `{p.name}` | {p.section} | {p.kind} | {p.range_text()} | {default} | {meaning} |")
    return "\n".join(rows) + "\n"
