import os

import pytest

from _planning_world import problem
from ompl_lqr.errors import InputError
from ompl_lqr.planning import registry
from ompl_lqr.planning.planner import LQRRRTstar

NAMES = ["bitstar", "informed_rrtstar", "lqr_rrtstar", "lqr_rrtstar_guided", "lqr_rrtstar_kinodynamic", "rrtconnect", "rrtstar", "rrtstar_lqr"]
CONTROL = ["oc_est", "oc_kpiece1", "oc_rrt"]   # built on a control problem: tests/test_kinodynamic.py


def test_every_shipped_config_loads_and_builds():
    assert registry.list_planners() == sorted(NAMES + CONTROL)
    assert [n for n in registry.list_planners() if registry.load_config(n).is_control] == CONTROL
    pr = problem()
    for name in NAMES:
        p = registry.make_planner(name, pr.si, pr.space)  # checker found on si for ours
        assert p.getName() == name
    assert isinstance(registry.make_planner("lqr_rrtstar", pr.si, pr.space), LQRRRTstar)


def test_unknown_name_lists_the_known_ones():
    with pytest.raises(InputError, match="known: bitstar, informed_rrtstar, lqr_rrtstar"):
        registry.load_config("nope")


@pytest.mark.parametrize("body, field", [
    ("name: bad\nplanner: og.Nope\n", "planner"),
    ("name: bad\nplanner: oc.Nope\n", "planner"),
    ("name: bad\nplanner: LQRRRTstar\nobjective: fast\n", "objective"),
    ("name: bad\nplanner: LQRRRTstar\ncolour: red\n", "colour"),
    ("name: other\nplanner: LQRRRTstar\n", "name"),
    ("name: bad\nplanner: og.RRTstar\nspace: {dt: 0.1}\n", "space"),
    ("name: bad\nplanner: LQRRRTstar\nspace: {horizon: 3}\n", "space.horizon"),
])
def test_bad_files_give_clear_errors(tmp_path, body, field):
    (tmp_path / "bad.yaml").write_text(body)
    with pytest.raises(InputError) as err:
        registry.load_config("bad", tmp_path)
    assert field in err.value.field


def test_undeclared_params_are_refused_when_the_file_is_read(tmp_path):
    """OMPL declares no 'wheels' for RRT*: refused when the file is read, not when planning starts
    (it used to surface only at make_planner, as a missing setWheels())."""
    (tmp_path / "bad.yaml").write_text("name: bad\nplanner: og.RRTstar\nparams: {wheels: 3}\n")
    with pytest.raises(InputError, match="declares no such parameter") as err:
        registry.load_config("bad", tmp_path)
    assert err.value.field == "bad.yaml: params.wheels"
    pr = problem()
    with pytest.raises(InputError, match="params.wheels"):
        registry.make_planner("rrtstar", pr.si, pr.space, wheels=3)


def test_load_config_parses_a_file_once_per_version_and_hands_out_copies(tmp_path):
    path = tmp_path / "mine.yaml"
    path.write_text("name: mine\nplanner: og.RRTConnect\nobjective: path_length\nparams: {range: 0.5}\n")
    first = registry.load_config(path)
    first.params["range"] = 99.0                      # a caller's change never reaches the next one
    assert registry.load_config(path).params == {"range": 0.5}
    path.write_text("name: mine\nplanner: og.RRTConnect\nobjective: path_length\nparams: {range: 0.25}\n")
    os.utime(path, ns=(1, 2))                          # a new version: another modification time
    assert registry.load_config(path).params == {"range": 0.25}
