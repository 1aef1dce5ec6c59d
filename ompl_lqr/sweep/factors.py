"""What a sweep factor changes: a patch of the base scenario (or scene) document.

A factor is a dotted path into the base YAML document (``controller.horizon``,
``planner.options.params.goal_bias``, ``structure.parts[0]``), or one of the named factors below,
each of which stands for a path (or, for ``parts``, a small transform of the document). A run's
document is the base document with every factor's value written in, then validated by the base's
own schema, so a factor is as valid as the field it sets: a path the schema does not know is refused
with the field named. The model-error, noise, disturbance and fault factors set the scenario's
``faults:`` section (:mod:`ompl_lqr.mission.fault_specs`): plant vs controller model, the state the
controller sees, impulses on the base, solver and actuator faults.

Two named factors set no field: ``seed`` fixes the run's seed (default: derived from the sweep
seed and the run index, :mod:`.design`) and ``severity`` multiplies every sampled number of the run.
"""
from __future__ import annotations

import copy
import re
from dataclasses import dataclass
from typing import Any, Callable

from ..errors import InputError

PATH = re.compile(r"^[A-Za-z_][\w-]*(\.[A-Za-z_][\w-]*|\[\d+\])*$")
_STEP = re.compile(r"\.?([A-Za-z_][\w-]*)|\[(\d+)\]")


@dataclass(frozen=True)
class NamedFactor:
    """A factor with a name: the document ``path`` it sets, or a ``transform(doc, value) -> doc``."""

    name: str
    help: str
    path: str | None = None
    transform: Callable[[dict, Any], dict] | None = None


def _first_parts(doc: dict, n) -> dict:
    """Build only the first ``n`` parts, in assembly order (as ``ompl-lqr assemble --parts N``)."""
    from ..mission.scenario import Scenario

    if isinstance(n, bool) or not isinstance(n, int):
        raise InputError("parts", n, "must be an integer number of parts")
    return Scenario.from_dict(doc, "the sweep's run document").with_overrides(parts=n).to_dict()


def _start_error(doc: dict, error) -> dict:
    """Move the start by ``error``: 3 numbers (position [m]) or 6 (position, then attitude [rad])."""
    values = error if isinstance(error, list) else None
    if values is None or len(values) not in (3, 6) or not all(
            isinstance(v, (int, float)) and not isinstance(v, bool) for v in values):
        raise InputError("initial_state_error", error, "must be 3 numbers (position [m]) or 6 (and attitude [rad])")
    out = copy.deepcopy(doc)
    start = out.setdefault("start", {})
    start["position"] = [float(p) + float(e) for p, e in zip(start.get("position", (0.0, 0.0, 0.0)), values[:3])]
    if len(values) == 6:
        start["attitude"] = [float(a) + float(e) for a, e in zip(start.get("attitude") or (0.0, 0.0, 0.0), values[3:])]
    return out


MISSION_FACTORS = {f.name: f for f in (
    NamedFactor("seed", "the run's seed (default: derived from the sweep seed and the run index)"),
    NamedFactor("severity", "multiplies every sampled number of the run (sets no field itself)"),
    NamedFactor("planner", "named planner configuration (planners/*.yaml)", "planner.name"),
    NamedFactor("controller", "tracking controller (nmpc, ltv-mpc, lqr, ...)", "controller.name"),
    NamedFactor("parts", "build only the first N parts", transform=_first_parts),
    NamedFactor("time_per_leg", "planning budget per leg [s]", "planner.time_per_leg"),
    NamedFactor("horizon", "MPC horizon [steps]", "controller.horizon"),
    NamedFactor("payload_mass", "each part's true mass [kg]", "part.mass"),
    NamedFactor("initial_state_error", "the robot starts this far from the scenario's start (it knows where it "
                "is): 3 numbers added to start.position [m], or 6 (then start.attitude [rad])", transform=_start_error),
    NamedFactor("iterations_per_leg", "planning budget per leg [planner iterations]", "planner.iterations_per_leg"),
    NamedFactor("mass_error", "plant masses x (1 + this): the controller's model keeps the nominal ones",
                "faults.mismatch.mass"),
    NamedFactor("inertia_error", "plant rotational inertias x (1 + this)", "faults.mismatch.inertia"),
    NamedFactor("payload_known", "whether the controller's model gets the carried part's mass",
                "faults.mismatch.payload_known"),
    NamedFactor("position_noise", "state-estimate noise on the position, standard deviation [m]",
                "faults.noise.position"),
    NamedFactor("attitude_noise", "state-estimate noise on the attitude, standard deviation [rad]",
                "faults.noise.attitude"),
    NamedFactor("sensor_noise", "the whole state-estimate noise (a mapping of standard deviations per state group)",
                "faults.noise"),
    NamedFactor("impulse", "impulse disturbance on the base [N s] (3 numbers)", "faults.impulse.impulse"),
    NamedFactor("disturbance", "the whole impulse disturbance (a mapping: impulse, times, every, first)",
                "faults.impulse"),
    NamedFactor("solver_fault", "solver failures (a mapping: kind, steps, probability)", "faults.solver"),
    NamedFactor("actuator_fault", "actuator degradation (a mapping: at, scale, inputs)", "faults.actuator"),
    NamedFactor("faults", "the whole faults: section (levels are mappings of fault kinds)", "faults"),
)}

PLAN_FACTORS = {f.name: f for f in (
    MISSION_FACTORS["seed"], MISSION_FACTORS["severity"], MISSION_FACTORS["planner"],
    NamedFactor("time", "planning budget [s]", "planner.time_per_leg"),
)}

NAMED = {"mission": MISSION_FACTORS, "plan": PLAN_FACTORS}
NO_FIELD = ("seed", "severity")


def resolve(kind: str, key: str, where: str) -> NamedFactor:
    """The factor ``key`` of a ``kind`` sweep: a named factor, or a dotted path (a NamedFactor whose
    path is ``key``); ``where`` names the spec field in errors."""
    named = NAMED[kind].get(key)
    if named is not None:
        return named
    if not PATH.match(key):
        raise InputError(where, key, f"not a named factor ({', '.join(NAMED[kind])}) nor a dotted path "
                                     "into the base document (e.g. controller.horizon)")
    return NamedFactor(key, f"the base document's {key}", key)


def set_path(doc: dict, path: str, value) -> None:
    """Write ``value`` at the dotted ``path`` of ``doc`` in place; missing (or null) mappings on the
    way are created, anything else in the way is an InputError naming the path."""
    steps = [(m.group(1), None if m.group(2) is None else int(m.group(2))) for m in _STEP.finditer(path)]
    node = doc
    for i, (key, index) in enumerate(steps):
        if key is not None and not isinstance(node, dict):
            raise InputError(path, value, f"{_prefix(steps, i - 1)} is not a mapping in the base document")
        if key is None and (not isinstance(node, list) or index >= len(node)):
            raise InputError(path, value, f"{_prefix(steps, i - 1)} has no item [{index}] in the base document")
        slot = key if key is not None else index
        if i == len(steps) - 1:
            node[slot] = copy.deepcopy(value)
        else:
            if key is not None and node.get(key) is None and steps[i + 1][0] is not None:
                node[key] = {}
            node = node[slot] if key is None else node.get(key)


def get_path(doc: dict, path: str):
    """The value at the dotted ``path`` of ``doc``; InputError when it is not there."""
    node = doc
    for m in _STEP.finditer(path):
        key, index = m.group(1), m.group(2)
        try:
            node = node[key] if key is not None else node[int(index)]
        except (KeyError, IndexError, TypeError):
            raise InputError(path, None, "not in the base document (an offset needs a value to add to)") from None
    return node


def added(base, offset, path: str):
    """``base + offset`` for numbers or equal-length lists of numbers (an ``offset: true`` draw)."""
    if isinstance(base, (int, float)) and isinstance(offset, (int, float)):
        return float(base) + float(offset)
    if isinstance(base, (list, tuple)) and isinstance(offset, list) and len(base) == len(offset):
        return [float(b) + float(o) for b, o in zip(base, offset)]
    raise InputError(path, offset, f"cannot add this draw to the base document's value {base!r}")


def _prefix(steps, i: int) -> str:
    text = ""
    for key, index in steps[:max(i, 0) + 1]:
        text += f"[{index}]" if key is None else (f".{key}" if text else key)
    return text


def apply(doc: dict, factors: list[tuple[NamedFactor, Any]]) -> dict:
    """A copy of ``doc`` with every factor's value written in: paths first, then transforms (which
    see the patched document)."""
    out = copy.deepcopy(doc)
    for factor, value in factors:
        if factor.path is not None:
            set_path(out, factor.path, value)
    for factor, value in factors:
        if factor.transform is not None:
            out = factor.transform(out, value)
    return out
