"""Parameters of OMPL's own planners (``og.RRTstar``, ...), checked against what OMPL declares.

OMPL declares a planner's parameters in its C++ constructor, ``declareParam<T>(name, setter, getter,
range)``, into the planner's ``ParamSet``; the range is a suggestion string such as ``"0.:.05:1."``
(low:step:high) or ``"0,1"`` (a bool). The Python bindings of the PyPI wheel (ompl 2.0.1) cannot
return the ParamSet (``planner.params()`` raises "Unable to convert function return value"), so
the narrowest honest route is:

* the parameter NAMES come from the installed OMPL at run time: ``printSettings()`` of a fresh
  instance lists the declared ones (:func:`declared`);
* each declaration's setter and range are transcribed below (:data:`DECLARATIONS`) from OMPL's
  ``declareParam`` calls (``src/ompl/geometric/planners/**/src/*.cpp``). The tests check the table
  against the installed library: every name is declared by it, every setter exists, every range
  string is compiled into its ``libompl.so``, every default lies in its range.

Two declared parameters cannot be set from Python (their setters are not bound: :data:`UNBOUND`).
A few parameters are declared without a range; for two of them OMPL's ``setup()`` throws outside
(0, 1] (KPIECE's), which the table records as ``setup_range``. Values are checked for type (a bool
for "0,1", an integer for integer ranges) and range, both bounds included, before OMPL sees them.
"""
from __future__ import annotations

import math
import numbers
from typing import NamedTuple

from ..errors import InputError


class Declared(NamedTuple):
    setter: str                       # the C++ setter declareParam binds (the bindings expose it)
    suggestion: str | None = None     # OMPL's range string
    setup_range: tuple | None = None  # (low, high]: what setup() enforces when no range is declared


_RANGE = Declared("setRange", "0.:1.:10000.")
_GOAL_BIAS = Declared("setGoalBias", "0.:.05:1.")
_BORDER = Declared("setBorderFraction", "0.:.05:1.")
_MIN_VALID = Declared("setMinValidPathFraction", None, (0.0, 1.0))
_FAILED = Declared("setFailedExpansionCellScoreFactor", None, (0.0, 1.0))
_INTERMEDIATE = Declared("setIntermediateStates", "0,1")
_RRTSTAR = {
    "range": _RANGE, "goal_bias": _GOAL_BIAS,
    "rewire_factor": Declared("setRewireFactor", "1.0:0.01:2.0"),
    "use_k_nearest": Declared("setKNearest", "0,1"),
    "delay_collision_checking": Declared("setDelayCC", "0,1"),
    "tree_pruning": Declared("setTreePruning", "0,1"),
    "prune_threshold": Declared("setPruneThreshold", "0.:.01:1."),
    "pruned_measure": Declared("setPrunedMeasure", "0,1"),
    "informed_sampling": Declared("setInformedSampling", "0,1"),
    "sample_rejection": Declared("setSampleRejection", "0,1"),
    "new_state_rejection": Declared("setNewStateRejection", "0,1"),
    "use_admissible_heuristic": Declared("setAdmissibleCostToCome", "0,1"),
    "ordered_sampling": Declared("setOrderedSampling", "0,1"),
    "ordering_batch_size": Declared("setBatchSize", "1:100:1000000"),
    "focus_search": Declared("setFocusSearch", "0,1"),
    "number_sampling_attempts": Declared("setNumSamplingAttempts", "10:10:100000"),
}
_FMT_COMMON = {
    "num_samples": Declared("setNumSamples", "10:10:1000000"),
    "radius_multiplier": Declared("setRadiusMultiplier", "0.1:0.05:50."),
    "cache_cc": Declared("setCacheCC", "0,1"),
    "heuristics": Declared("setHeuristics", "0,1"),
    "extended_fmt": Declared("setExtendedFMT", "0,1"),
}

DECLARATIONS: dict[str, dict[str, Declared]] = {
    "RRT": {"range": _RANGE, "goal_bias": _GOAL_BIAS, "intermediate_states": _INTERMEDIATE},
    "RRTConnect": {"range": _RANGE, "intermediate_states": _INTERMEDIATE},
    "RRTstar": _RRTSTAR,
    "InformedRRTstar": _RRTSTAR,   # RRTstar's declarations, some removed again by the subclass
    "SORRTstar": _RRTSTAR,
    "AORRTC": {},
    "KPIECE1": {"range": _RANGE, "goal_bias": _GOAL_BIAS, "border_fraction": _BORDER,
                "failed_expansion_score_factor": _FAILED, "min_valid_path_fraction": _MIN_VALID},
    "BKPIECE1": {"range": _RANGE, "border_fraction": _BORDER, "failed_expansion_score_factor": _FAILED,
                 "min_valid_path_fraction": _MIN_VALID},
    "LBKPIECE1": {"range": _RANGE, "border_fraction": _BORDER, "min_valid_path_fraction": _MIN_VALID},
    "PRM": {"max_nearest_neighbors": Declared("setMaxNearestNeighbors", "8:1000")},
    "PRMstar": {},
    "FMT": {**_FMT_COMMON, "use_k_nearest": Declared("setNearestK", "0,1")},
    "BFMT": {**_FMT_COMMON, "nearest_k": Declared("setNearestK", "0,1"),
             "balanced": Declared("setExploration", "0,1"), "optimality": Declared("setTermination", "0,1")},
    "BITstar": {
        "rewire_factor": Declared("setRewireFactor", "1.0:0.01:3.0"),
        "samples_per_batch": Declared("setSamplesPerBatch", "1:1:1000000"),
        "use_k_nearest": Declared("setUseKNearest", "0,1"),
        "use_graph_pruning": Declared("setPruning", "0,1"),
        "prune_threshold_as_fractional_cost_change": Declared("setPruneThresholdFraction", "0.0:0.01:1.0"),
        "delay_rewiring_to_first_solution": Declared("setDelayRewiringUntilInitialSolution", "0,1"),
        "use_just_in_time_sampling": Declared("setJustInTimeSampling", "0,1"),
        "drop_unconnected_samples_on_prune": Declared("setDropSamplesOnPrune", "0,1"),
        "stop_on_each_solution_improvement": Declared("setStopOnSolnImprovement", "0,1"),
        "use_strict_queue_ordering": Declared("setStrictQueueOrdering", "0,1"),
        "find_approximate_solutions": Declared("setConsiderApproximateSolutions", "0,1"),
    },
}

# OMPL's control planners (``oc.<Class>``, the kinodynamic problem): control RRT declares these two
# (src/ompl/control/planners/rrt/src/RRT.cpp); control EST and KPIECE1 declare none the bindings set.
CONTROL_DECLARATIONS: dict[str, dict[str, Declared]] = {
    "RRT": {"goal_bias": _GOAL_BIAS, "intermediate_states": _INTERMEDIATE},
    "EST": {},
    "KPIECE1": {},
}

# Declared, but the wheel's bindings do not expose the setter: refused with that reason.
UNBOUND = {("BFMT", "balanced"), ("BFMT", "optimality")}

_DECLARED: dict[str, dict[str, str]] = {}
_PROBES: list = []   # probe planners stay alive: destroying some (og.AORRTC) crashes the 2.0.1 wheel


def declared(planner_class: str, module: str = "og") -> dict[str, str]:
    """Name -> default value (as OMPL prints it) of every parameter the installed OMPL declares for
    ``<module>.<planner_class>`` (module ``og`` or ``oc``), read from ``printSettings()`` of an
    instance on a 1-D probe space (a 1-D control space for ``oc``)."""
    key = f"{module}.{planner_class}"
    if key not in _DECLARED:
        from ompl import base as ob
        from ompl import util as ou

        space = ob.RealVectorStateSpace(1)
        bounds = ob.RealVectorBounds(1)
        bounds.setLow(0.0)
        bounds.setHigh(1.0)
        space.setBounds(bounds)
        if module == "oc":
            from ompl import control as oc

            controls = oc.RealVectorControlSpace(space, 1)
            controls.setBounds(bounds)
            si = oc.SpaceInformation(space, controls)
            cls = getattr(oc, planner_class)
        else:
            from ompl import geometric as og

            si, controls = ob.SpaceInformation(space), None
            cls = getattr(og, planner_class)
        level = ou.getLogLevel()
        ou.setLogLevel(ou.LOG_ERROR)   # some getters warn that their option is obsolete
        try:
            planner = cls(si)
            text = planner.printSettings()
        finally:
            ou.setLogLevel(level)
        _PROBES.append((space, controls, si, planner))
        _DECLARED[key] = dict(line.split(" = ", 1) for line in text.splitlines() if " = " in line)
    return _DECLARED[key]


def check(planner_class: str, params: dict, where: str = "params", module: str = "og") -> dict:
    """``params`` checked against <module>.<planner_class>'s declared parameters: names, types,
    ranges. Returns name -> (setter, value); InputError(``where.name``, value, reason) otherwise."""
    names = declared(planner_class, module)
    table = (CONTROL_DECLARATIONS if module == "oc" else DECLARATIONS).get(planner_class, {})
    label = f"{module}.{planner_class}"
    out = {}
    for key, value in params.items():
        field = f"{where}.{key}"
        if key not in names:
            known = ", ".join(sorted(names)) or "none"
            raise InputError(field, value, f"{label} declares no such parameter; it declares: {known}")
        row = table.get(key)
        if row is None:
            raise InputError(field, value, f"{label} declares it, but ompl_lqr does not know its "
                                           "setter (planning/ompl_params.py DECLARATIONS)")
        if (planner_class, key) in UNBOUND:
            raise InputError(field, value, f"{label} declares it, but the OMPL Python bindings do not "
                                           f"expose its setter {row.setter}()")
        out[key] = (row.setter, check_value(row, value, field, planner_class))
    return out


def check_value(row: Declared, value, field: str, planner_class: str = "?"):
    """``value`` against one declaration: a bool for "0,1", else a finite number (an integer for an
    integer range) within the declared range (bounds included)."""
    origin = f"og.{planner_class}'s declared range"
    if row.suggestion == "0,1":
        if not isinstance(value, bool):
            raise InputError(field, value, f"must be true or false ({origin}: 0,1)")
        return value
    if isinstance(value, bool) or not isinstance(value, numbers.Real) or not math.isfinite(value):
        raise InputError(field, value, "must be a finite number")
    if row.suggestion is not None:
        low, high, integer = parse_suggestion(row.suggestion)
        if integer and value != int(value):
            raise InputError(field, value, f"must be an integer ({origin}: {row.suggestion})")
        if not low <= value <= high:
            raise InputError(field, value, f"must be in [{low:g}, {high:g}] ({origin}: {row.suggestion})")
        return int(value) if integer else float(value)
    if row.setup_range is not None:
        low, high = row.setup_range
        if not low < value <= high:
            raise InputError(field, value, f"must be in ({low:g}, {high:g}] (og.{planner_class}.setup() "
                                           "refuses other values)")
    return float(value)


def parse_suggestion(text: str) -> tuple[float, float, bool]:
    """(low, high, integer) of an OMPL range string ``low:step:high`` or ``low:high``."""
    parts = text.split(":")
    low, high = float(parts[0]), float(parts[-1])
    integer = not any(c in text for c in ".eE")
    return low, high, integer
