"""Factors as patches of the base document: dotted paths, named factors, transforms."""
import pytest

from ompl_lqr.errors import InputError
from ompl_lqr.mission.scenario import Scenario
from ompl_lqr.sweep import factors as fx


def test_set_path_writes_nested_mappings_and_list_items_in_place():
    doc = {"planner": {"name": "a", "options": {}}, "structure": {"parts": [[0, 0, 0], [1, 1, 1]]}, "x": None}
    fx.set_path(doc, "planner.options.params.seed", 4)
    fx.set_path(doc, "structure.parts[1]", [2, 2, 2])
    fx.set_path(doc, "x.y", 1)                       # a null on the way becomes a mapping
    assert doc["planner"]["options"] == {"params": {"seed": 4}}
    assert doc["structure"]["parts"] == [[0, 0, 0], [2, 2, 2]]
    assert doc["x"] == {"y": 1}


@pytest.mark.parametrize("path, why", [("planner.name.deeper", "planner.name is not a mapping"),
                                       ("structure.parts[5]", "has no item [5]"),
                                       ("planner[0]", "planner has no item [0]")])
def test_set_path_refuses_what_is_in_the_way(path, why):
    doc = {"planner": {"name": "a"}, "structure": {"parts": [[0, 0, 0]]}}
    with pytest.raises(InputError, match=why.replace("[", r"\[").replace("]", r"\]")) as exc:
        fx.set_path(doc, path, 1)
    assert exc.value.field == path


def test_get_path_and_added():
    doc = {"start": {"position": [1.0, 2.0, 3.0]}, "part": {"mass": 1.0}}
    assert fx.added(fx.get_path(doc, "start.position"), [0.5, 0.0, -1.0], "start.position") == [1.5, 2.0, 2.0]
    assert fx.added(fx.get_path(doc, "part.mass"), 0.25, "part.mass") == 1.25
    with pytest.raises(InputError, match="not in the base document"):
        fx.get_path(doc, "start.velocity")
    with pytest.raises(InputError, match="cannot add"):
        fx.added([1.0, 2.0], [1.0], "start.position")


def test_resolve_named_factor_path_and_garbage():
    assert fx.resolve("mission", "controller", "grid.controller").path == "controller.name"
    assert fx.resolve("mission", "controller.horizon", "grid.x").path == "controller.horizon"
    assert fx.resolve("plan", "time", "set.time").path == "planner.time_per_leg"
    with pytest.raises(InputError) as exc:
        fx.resolve("mission", "two words", "grid.two words")
    assert exc.value.field == "grid.two words" and "dotted path" in exc.value.reason


def test_every_named_factor_either_sets_a_field_or_is_one_of_the_fieldless_two():
    for table in fx.NAMED.values():
        for name, f in table.items():
            assert (f.path is None and f.transform is None) == (name in fx.NO_FIELD), name
            assert f.path is None or fx.PATH.match(f.path), f.path


def test_apply_copies_and_runs_transforms_on_the_patched_document():
    base = Scenario.load("pyramid_assembly").to_dict()
    doc = fx.apply(base, [(fx.MISSION_FACTORS["parts"], 2), (fx.resolve("mission", "structure.spacing", "s"), 0.5)])
    assert base["structure"]["spacing"] == 0.4 and base["structure"]["layout"] == "pyramid"   # untouched
    expected = Scenario.load("pyramid_assembly").model_copy(
        update={"structure": Scenario.load("pyramid_assembly").structure.model_copy(update={"spacing": 0.5})})
    assert doc["structure"]["parts"] == expected.targets()[:2].tolist()   # the first two of the wider pyramid


def test_parts_transform_refuses_a_non_integer():
    base = Scenario.load("pyramid_assembly").to_dict()
    with pytest.raises(InputError, match="integer"):
        fx.apply(base, [(fx.MISSION_FACTORS["parts"], 1.5)])


def test_initial_state_error_moves_the_start():
    base = Scenario.load("pyramid_assembly").to_dict()
    moved = fx.apply(base, [(fx.MISSION_FACTORS["initial_state_error"], [0.01, -0.02, 0.0])])
    assert moved["start"]["position"] == [p + e for p, e in zip(base["start"]["position"], [0.01, -0.02, 0.0])]
    assert moved["start"]["attitude"] == base["start"]["attitude"]
    turned = fx.apply(base, [(fx.MISSION_FACTORS["initial_state_error"], [0, 0, 0, 0.0, 0.0, 0.1])])
    assert turned["start"]["attitude"][2] == base["start"]["attitude"][2] + 0.1
    with pytest.raises(InputError, match="3 numbers"):
        fx.apply(base, [(fx.MISSION_FACTORS["initial_state_error"], 0.01)])
