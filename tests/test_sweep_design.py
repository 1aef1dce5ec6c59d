"""The design: run indices, seeds and draws fixed by the spec alone; documents; errors blamed on
the spec field that caused them."""
import itertools

import numpy as np
import pytest

from ompl_lqr.errors import InputError, SceneError
from ompl_lqr.mission.scenario import Scenario
from ompl_lqr.sweep.design import Design, check_document, run_seed
from ompl_lqr.sweep.spec import SweepSpec

BASE = Scenario.load("pyramid_assembly").to_dict()


def design(**fields) -> Design:
    return Design(SweepSpec.from_dict({"name": "d", "base": "pyramid_assembly", **fields}), BASE)


def test_runs_follow_the_index_formula():
    d = design(grid={"controller": ["lqr", "ltv-mpc"], "parts": [1, 2, 3]}, repeat=2,
               sample={"count": 4, "seed": 9, "factors": {"payload_mass": {"uniform": [0.5, 1.5]}}})
    runs = list(d.runs())
    assert [r.index for r in runs] == list(range(len(d))) == list(range(48))
    expected = []   # the plain reference: cells (last factor fastest) x draws x repeats
    for c, (ctrl, parts) in enumerate(itertools.product(["lqr", "ltv-mpc"], [1, 2, 3])):
        for j in range(4):
            for r in range(2):
                expected.append(((c * 4 + j) * 2 + r, ctrl, parts, j))
    for run, (index, ctrl, parts, j) in zip(runs, expected):
        assert (run.index, run.values["controller"], run.values["parts"]) == (index, ctrl, parts)
        draw = np.random.default_rng(np.random.SeedSequence(9, spawn_key=(j,))).uniform(0.5, 1.5)
        assert run.values["payload_mass"] == draw


def test_run_seeds_come_from_the_sweep_seed_and_the_index():
    runs = list(design(seed=5, repeat=50).runs())
    for run in runs:
        state = np.random.SeedSequence(5, spawn_key=(run.index,)).generate_state(1, np.uint32)[0]
        assert run.seed == int(state) == run_seed(5, run.index)
    assert len({r.seed for r in runs}) == 50 and all(1 <= r.seed < 2**32 for r in runs)
    assert [r.seed for r in design(seed=6, repeat=50).runs()] != [r.seed for r in runs]


def test_draws_are_paired_across_cells_and_stable_when_count_grows():
    small = design(grid={"controller": ["lqr", "ltv-mpc"]},
                   sample={"count": 3, "seed": 2, "factors": {"payload_mass": {"normal": [1.0, 0.1]}}})
    big = design(grid={"controller": ["lqr", "ltv-mpc"]},
                 sample={"count": 5, "seed": 2, "factors": {"payload_mass": {"normal": [1.0, 0.1]}}})
    by_cell = {}
    for run in small.runs():
        by_cell.setdefault(run.values["controller"], []).append(run.values["payload_mass"])
    assert by_cell["lqr"] == by_cell["ltv-mpc"]
    big_lqr = [r.values["payload_mass"] for r in big.runs() if r.values["controller"] == "lqr"]
    assert big_lqr[:3] == by_cell["lqr"]


def test_severity_scales_the_sampled_numbers_and_seed_factor_sets_the_seed():
    d = design(grid={"severity": [0.0, 2.0], "seed": [7, 8]},
               sample={"count": 1, "seed": 1, "factors": {"start.position": {"normal": [0, 0.01], "size": 3,
                                                                             "offset": True}}})
    runs = list(d.runs())
    zero, double = [r for r in runs if r.values["severity"] == 0.0], [r for r in runs if r.values["severity"] == 2.0]
    assert all(v == 0.0 for r in zero for v in r.values["start.position"])
    one = np.random.default_rng(np.random.SeedSequence(1, spawn_key=(0,))).normal(0, 0.01, size=3)
    assert np.allclose(double[0].values["start.position"], 2 * one, atol=1e-15)
    assert [r.seed for r in runs] == [7, 8, 7, 8] and "seed" not in d.columns
    doc = d.document(double[0])   # the offset is added to the base's start
    assert np.allclose(doc["start"]["position"], np.asarray(BASE["start"]["position"]) + 2 * one, atol=1e-15)


def test_document_applies_set_grid_and_draws():
    d = design(set={"parts": 2, "planner.options.params.stop_on_first": True}, grid={"controller": ["lqr"]})
    doc = d.document(next(d.runs()))
    scenario = check_document("mission", doc)
    assert scenario.controller.name == "lqr" and len(scenario.targets()) == 2
    assert scenario.planner.options["params"] == {"stop_on_first": True}
    assert BASE["controller"]["name"] == "nmpc"   # the base is never modified


@pytest.mark.parametrize("fields, field, words", [
    ({"grid": {"controller": ["lqr", "nope"]}}, "grid.controller[1]", "unknown controller"),
    ({"grid": {"planner": ["nope"]}}, "grid.planner[0]", "unknown planner"),
    ({"set": {"parts": 40}}, "set.parts", "1..10"),
    ({"grid": {"controller.horizon": [10, 0]}}, "grid.controller.horizon[1]", "greater than or equal to 1"),
    ({"grid": {"planner.options.params.goal_bias": [7]}}, "grid.planner.options.params.goal_bias[0]", "[0, 1]"),
    ({"grid": {"mass_error": [0.1, -1.5]}}, "grid.mass_error[1]", "greater than -1"),
    ({"set": {"position_noise": -0.01}}, "set.position_noise", "greater than or equal to 0"),
    ({"set": {"planner": "rrtconnect", "planner.options.params.stop_on_first": True}},
     "set.planner.options.params.stop_on_first", "declares no such parameter"),
    ({"sample": {"count": 2, "factors": {"part.mass": {"uniform": [-2, -1]}}}}, "sample.factors.part.mass",
     "greater than or equal to 0"),
    ({"grid": {"seed": [1]}, "repeat": 2}, "repeat", "same run"),
])
def test_validate_blames_the_spec_field(fields, field, words):
    with pytest.raises(InputError) as exc:
        design(**fields).validate()
    assert exc.value.field == field, str(exc.value)
    assert words in str(exc.value)


def test_sampled_seed_is_refused():
    with pytest.raises(InputError, match="grid"):
        design(sample={"count": 1, "factors": {"seed": {"integers": [1, 3]}}})


def test_columns_are_the_varying_factors():
    d = design(set={"parts": 1}, grid={"controller": ["lqr"], "seed": [3]},
               sample={"count": 1, "factors": {"payload_mass": {"uniform": [0, 1]}}})
    assert d.columns == ["controller", "payload_mass"]


def test_a_case_level_sets_several_fields_under_one_label():
    d = design(grid={"planner": ["rrtconnect", {"case": "first", "set": {
        "planner": "lqr_rrtstar", "planner.options.params.stop_on_first": True}}]})
    runs = list(d.runs())
    assert [r.values["planner"] for r in runs] == ["rrtconnect", "first"]
    plain, case = (check_document("mission", d.document(r)) for r in runs)
    assert (plain.planner.name, plain.planner.options) == ("rrtconnect", {})
    assert (case.planner.name, case.planner.options) == ("lqr_rrtstar", {"params": {"stop_on_first": True}})


@pytest.mark.parametrize("level, field", [
    ({"case": "c", "set": {"controller": "nope"}}, "grid.controller[1].set.controller"),
    ({"case": "c", "set": {"seed": 3}}, "grid.controller[1].set"),
])
def test_a_bad_case_is_blamed_on_its_field(level, field):
    with pytest.raises(InputError) as exc:
        design(grid={"controller": ["lqr", level]}).validate()
    assert exc.value.field == field, str(exc.value)


@pytest.mark.parametrize("level, field", [({"case": "c"}, "grid.controller[0].set"),
                                          ({"case": "", "set": {"a.b": 1}}, "grid.controller[0].case"),
                                          ({"case": "c", "set": {}}, "grid.controller[0].set"),
                                          ({"case": "c", "set": {"a.b": 1}, "extra": 1}, "grid.controller[0].extra")])
def test_a_malformed_case_is_refused(level, field):
    with pytest.raises(SceneError) as exc:
        SweepSpec.from_dict({"name": "d", "base": "pyramid_assembly", "grid": {"controller": [level]}})
    assert exc.value.field == field and "case" in str(exc.value)


def test_seed_fields_get_the_run_seed():
    d = design(repeat=2, seed_fields=["planner.options.params.seed"])
    runs = list(d.runs())
    assert [d.document(r)["planner"]["options"]["params"]["seed"] for r in runs] == [r.seed for r in runs]
    d.validate()
    faults = design(repeat=2, seed_fields=["faults.seed"])
    faults.validate()
    assert [faults.document(r)["faults"]["seed"] for r in faults.runs()] == [r.seed for r in faults.runs()]
    with pytest.raises(InputError) as exc:
        design(seed_fields=["faults.nope"]).validate()
    assert exc.value.field == "seed_fields[0]"
