import pytest

from _planning_world import problem
from ompl_lqr.errors import InputError
from ompl_lqr.planning import registry
from ompl_lqr.planning.planner import LQRRRTstar

NAMES = ["bitstar", "informed_rrtstar", "lqr_rrtstar", "lqr_rrtstar_guided", "rrtconnect", "rrtstar", "rrtstar_lqr"]


def test_every_shipped_config_loads_and_builds():
    assert registry.list_planners() == NAMES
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


def test_bad_params_name_the_setter(tmp_path):
    (tmp_path / "bad.yaml").write_text("name: bad\nplanner: og.RRTstar\nparams: {wheels: 3}\n")
    pr = problem()
    with pytest.raises(InputError, match="setWheels"):
        registry.make_planner("bad", pr.si, pr.space, directory=tmp_path)
