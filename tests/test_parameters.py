"""The LQR-RRT* parameter table: validation, the planner attributes, the registry mapping,
parameters() and the docs list it generates."""
import re
from pathlib import Path

import numpy as np
import pytest

from _planning_world import problem, space
from ompl_lqr.errors import InputError
from ompl_lqr.planning import parameters, registry
from ompl_lqr.planning.parameters import BY_NAME, PARAMETERS
from ompl_lqr.planning.planner import LQRRRTstar

DOCS = Path(__file__).resolve().parent.parent / "docs" / "planning.md"


def test_docs_parameter_list_is_the_table():
    text = DOCS.read_text()
    m = re.search(r"<!-- parameters:[^\n]*-->\n(.*?)<!-- /parameters -->", text, re.S)
    assert m, "docs/planning.md lost its parameter markers"
    assert m.group(1) == parameters.markdown_table()
    assert all(f"| `{p.name}` |" in m.group(1) for p in PARAMETERS)


@pytest.mark.parametrize("name, value", [
    ("goal_bias", "abc"), ("goal_bias", 2.0), ("goal_bias", float("nan")), ("goal_bias", True),
    ("gamma", -1.0), ("gamma", 0.0), ("k_nearest", 0), ("k_nearest", 2.5), ("max_near", "30"),
    ("max_candidates", None), ("seed", -1), ("stop_on_first", "yes"), ("stop_on_first", 1),
    ("attitude_band", 0.0), ("interpolated_attitude", 1.5), ("max_attitude_step", -0.1),
])
def test_bad_planner_values_name_the_parameter_and_value(name, value):
    pr = problem()
    with pytest.raises(InputError) as err:
        LQRRRTstar(pr.si, pr.space, pr.checker, **{name: value})
    assert err.value.field == name and err.value.value is value
    p = LQRRRTstar(pr.si, pr.space, pr.checker)
    before = getattr(p, name)
    with pytest.raises(InputError) as err:
        setattr(p, name, value)                     # the attributes check the same way
    assert err.value.field == name and getattr(p, name) == before


@pytest.mark.parametrize("name, value", [
    ("dt", "abc"), ("dt", -0.1), ("steer_steps", 0), ("reach_tolerance", 1.0), ("metric", "nearest"),
    ("attitude_bin", 0), ("steer_model", "exact"), ("connect_steps", 0.5), ("Q", "abc"),
])
def test_bad_space_settings_name_the_setting_and_value(name, value):
    with pytest.raises(InputError) as err:
        space(**{name: value})
    assert err.value.field == name
    with pytest.raises(InputError) as err:
        space().replace(**{name: value})
    assert err.value.field == name


def test_values_are_normalised_and_defaults_are_the_table():
    pr = problem()
    p = LQRRRTstar(pr.si, pr.space, pr.checker, k_nearest=np.int64(5), goal_bias=1, gamma=None, max_near=8.0)
    assert p.k_nearest == 5 and type(p.k_nearest) is int
    assert p.goal_bias == 1.0 and type(p.goal_bias) is float
    assert p.max_near == 8 and type(p.max_near) is int and p.gamma is None
    plain = LQRRRTstar(pr.si, pr.space, pr.checker)
    for name in parameters.names("planner"):
        assert getattr(plain, name) == BY_NAME[name].default, name
    sp = space(Q=None, R=None, dt=0.1, steer_steps=30)   # _planning_world's Q, R replaced by the defaults
    for name in ("reach_tolerance", "metric", "attitude_bin", "steer_model", "connect_steps"):
        assert getattr(sp, name) == BY_NAME[name].default, name
    np.testing.assert_array_equal(sp.Q, np.eye(4))
    np.testing.assert_array_equal(sp.R, np.eye(2))


def test_parameters_reports_every_row():
    pr = problem()
    p = registry.make_planner("lqr_rrtstar", pr.si, pr.space, seed=4)
    got = p.parameters()
    assert list(got) == [q.name for q in PARAMETERS]
    for name in parameters.names("planner"):
        assert got[name] == getattr(p, name)
    sp = p.space
    assert got["dt"] == sp.dt == 0.2 and got["steer_steps"] == sp.steer_steps == 15   # lqr_rrtstar.yaml
    assert got["Q"] == np.diag(sp.Q).tolist() and got["R"] == np.diag(sp.R).tolist()
    assert got["connect_steps"] == 4 * sp.steer_steps       # null in the file: the budget in use


def test_seed_attribute_restarts_the_sampler():
    pr = problem()
    p = LQRRRTstar(pr.si, pr.space, pr.checker)
    p.rng.random(5)
    p.seed = 11
    np.testing.assert_array_equal(p.rng.random(3), np.random.default_rng(11).random(3))


def test_registry_routes_overrides_and_checks_sections(tmp_path):
    pr = problem()
    p = registry.make_planner("lqr_rrtstar", pr.si, pr.space, dt=0.05, goal_bias=0.3, metric="sample")
    assert p.goal_bias == 0.3 and p.space.dt == 0.05 and p.space.metric == "sample"
    assert p.space.steer_steps == 15                          # the file's space section still applies
    assert pr.space.dt == 0.1 and pr.space.metric == "attitude_grid"   # the problem's space untouched
    with pytest.raises(InputError) as err:
        registry.make_planner("lqr_rrtstar", pr.si, pr.space, wheels=3)
    assert "wheels" in err.value.field
    cases = [("params: {dt: 0.1}", "params.dt", "space"), ("space: {goal_bias: 0.1}", "space.goal_bias", "params"),
             ("params: {goal_bias: abc}", "params.goal_bias", "number"),
             ("space: {steer_model: exact}", "space.steer_model", "linear")]
    for body, field, words in cases:
        (tmp_path / "bad.yaml").write_text(f"name: bad\nplanner: LQRRRTstar\n{body}\n")
        with pytest.raises(InputError) as err:
            registry.load_config("bad", tmp_path)
        assert err.value.field == f"bad.yaml: {field}" and words in err.value.reason


def test_split_and_names_cover_the_table():
    planner, space_ = parameters.split({"dt": 0.1, "goal_bias": 0.2, "Q": 1.0})
    assert planner == {"goal_bias": 0.2} and space_ == {"dt": 0.1, "Q": 1.0}
    assert set(parameters.names("planner")) | set(parameters.names("space")) == set(BY_NAME)
    assert not set(parameters.names("planner")) & set(parameters.names("space"))
    with pytest.raises(InputError):
        parameters.split({"horizon": 3})
    with pytest.raises(InputError, match="section"):
        parameters.names("robot")
