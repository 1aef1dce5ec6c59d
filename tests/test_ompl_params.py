"""The transcribed OMPL parameter declarations agree with the installed OMPL: every planner class of
ompl.geometric is covered, every name is declared, every setter exists, every range string is compiled
into libompl.so, every default lies in its range, and the setup() ranges are what OMPL enforces."""
from __future__ import annotations

import math
from pathlib import Path

import pytest
from ompl import base as ob
from ompl import geometric as og

from ompl_lqr.errors import InputError
from ompl_lqr.planning import ompl_params

PLANNER_CLASSES = sorted(n for n in dir(og) if isinstance(getattr(og, n), type) and hasattr(getattr(og, n), "printSettings"))
KEEP = []   # planners built here stay alive (destroying an og.AORRTC crashes the 2.0.1 wheel)


def probe_si():
    space = ob.RealVectorStateSpace(2)
    bounds = ob.RealVectorBounds(2)
    bounds.setLow(0.0)
    bounds.setHigh(1.0)
    space.setBounds(bounds)
    si = ob.SpaceInformation(space)
    si.setStateValidityChecker(lambda s: True)
    si.setup()
    KEEP.append((space, si))
    return si


def test_every_planner_class_of_the_bindings_has_its_declarations():
    assert PLANNER_CLASSES and set(PLANNER_CLASSES) == set(ompl_params.DECLARATIONS)


@pytest.mark.parametrize("name", sorted(ompl_params.DECLARATIONS))
def test_names_and_setters_match_the_installed_ompl(name):
    declared = ompl_params.declared(name)
    table = ompl_params.DECLARATIONS[name]
    assert set(declared) <= set(table), f"declared by OMPL but not transcribed: {set(declared) - set(table)}"
    cls = getattr(og, name)
    for key in declared:
        bound = (name, key) not in ompl_params.UNBOUND
        assert hasattr(cls, table[key].setter) == bound, (key, table[key].setter)


def test_a_declared_parameter_without_a_bound_setter_is_refused_clearly():
    with pytest.raises(InputError, match="do not expose its setter setExploration"):
        ompl_params.check("BFMT", {"balanced": True})


def test_every_range_string_is_compiled_into_libompl():
    import ompl

    library = (Path(ompl.__file__).parent / "libompl.so").read_bytes()
    strings = {row.suggestion for table in ompl_params.DECLARATIONS.values() for row in table.values() if row.suggestion}
    for text in strings:
        assert text.encode() + b"\0" in library, text


@pytest.mark.parametrize("name", sorted(ompl_params.DECLARATIONS))
def test_defaults_lie_in_the_declared_ranges(name):
    for key, default in ompl_params.declared(name).items():
        row = ompl_params.DECLARATIONS[name][key]
        if row.suggestion in (None, "0,1"):
            continue
        if (name, key) == ("PRM", "max_nearest_neighbors"):
            continue   # printSettings shows 0 before setup() creates the k-strategy (k = 10 then)
        low, high, _ = ompl_params.parse_suggestion(row.suggestion)
        assert low <= float(default) <= high, (key, default, row.suggestion)


@pytest.mark.parametrize("name,setter", [("KPIECE1", "setFailedExpansionCellScoreFactor"),
                                         ("KPIECE1", "setMinValidPathFraction"),
                                         ("BKPIECE1", "setFailedExpansionCellScoreFactor"),
                                         ("LBKPIECE1", "setMinValidPathFraction")])
def test_setup_ranges_are_what_ompl_enforces(name, setter):
    row = next(r for r in ompl_params.DECLARATIONS[name].values() if r.setter == setter)
    low, high = row.setup_range
    for value, ok in ((low, False), (high, True), (high + 0.5, False)):
        planner = getattr(og, name)(probe_si())
        KEEP.append(planner)
        getattr(planner, setter)(value)
        if ok:
            planner.setup()
        else:
            with pytest.raises(RuntimeError, match=r"range \(0,1\]"):
                planner.setup()


@pytest.mark.parametrize("params,field,message", [
    ({"goal_bias": -0.5}, "params.goal_bias", r"\[0, 1\]"),
    ({"range": -5}, "params.range", r"\[0, 10000\]"),
    ({"rewire_factor": 2.5}, "params.rewire_factor", r"1.0:0.01:2.0"),
    ({"ordering_batch_size": 2.5}, "params.ordering_batch_size", "integer"),
    ({"use_k_nearest": 1}, "params.use_k_nearest", "true or false"),
    ({"goal_bias": "abc"}, "params.goal_bias", "finite number"),
    ({"goal_bias": math.nan}, "params.goal_bias", "finite number"),
    ({"goal_bias": True}, "params.goal_bias", "finite number"),
    ({"wheels": 3}, "params.wheels", "declares no such parameter"),
])
def test_bad_values_are_refused_with_the_declared_range(params, field, message):
    with pytest.raises(InputError, match=message) as err:
        ompl_params.check("RRTstar", params)
    assert err.value.field == field


def test_good_values_are_normalised_with_their_setter():
    out = ompl_params.check("RRTstar", {"range": 2, "goal_bias": 1, "use_k_nearest": False, "ordering_batch_size": 100.0})
    assert out == {"range": ("setRange", 2.0), "goal_bias": ("setGoalBias", 1.0),
                   "use_k_nearest": ("setKNearest", False), "ordering_batch_size": ("setBatchSize", 100)}
    assert isinstance(out["ordering_batch_size"][1], int)
    with pytest.raises(InputError, match="declares no such parameter"):   # removed again by InformedRRTstar
        ompl_params.check("InformedRRTstar", {"tree_pruning": True})


def test_range_strings_parse():
    assert ompl_params.parse_suggestion("0.:.05:1.") == (0.0, 1.0, False)
    assert ompl_params.parse_suggestion("8:1000") == (8.0, 1000.0, True)
    assert ompl_params.parse_suggestion("10:10:100000") == (10.0, 100000.0, True)


def test_control_planners_are_checked_against_their_own_declarations():
    """oc.RRT declares goal_bias and intermediate_states (control/planners/rrt/src/RRT.cpp): names from
    the installed OMPL, setters bound; a geometric-only name is refused for the control class."""
    from ompl_lqr.planning.ompl_params import CONTROL_DECLARATIONS, check, declared

    assert set(CONTROL_DECLARATIONS["RRT"]) <= set(declared("RRT", module="oc"))
    ok = check("RRT", {"goal_bias": 0.1, "intermediate_states": True}, "p", module="oc")
    assert ok == {"goal_bias": ("setGoalBias", 0.1), "intermediate_states": ("setIntermediateStates", True)}
    with pytest.raises(InputError, match="oc.RRT declares no such parameter"):
        check("RRT", {"range": 1.0}, "p", module="oc")
    with pytest.raises(InputError, match=r"p\.goal_bias"):
        check("RRT", {"goal_bias": 1.5}, "p", module="oc")
