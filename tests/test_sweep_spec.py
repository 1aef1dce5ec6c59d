"""The sweep spec: schema, distributions, loading, and bad specs refused with the field named."""
import numpy as np
import pytest
import yaml

from ompl_lqr import cli
from ompl_lqr.errors import SceneError
from ompl_lqr.sweep.spec import Distribution, SweepSpec, shipped_specs

BASE = {"name": "s", "base": "pyramid_assembly"}


def test_shipped_specs_load_and_plan():
    from ompl_lqr.sweep import plan

    assert {"two_part_seeds", "two_part_monte_carlo", "two_part_mismatch", "two_part_mismatch_severity"} <= \
        set(shipped_specs())
    for name in shipped_specs():
        spec = SweepSpec.load(name)
        assert spec.name == name and spec.run_count >= 1
        assert len(plan(spec)) == spec.run_count


def test_the_monte_carlo_sets_the_scenario_s_faults_section():
    from ompl_lqr.mission.scenario import Scenario
    from ompl_lqr.sweep import plan

    design = plan(SweepSpec.load("two_part_mismatch"))
    run = next(design.runs())
    faults = Scenario.from_dict(design.document(run), "run 0").faults
    assert faults.mismatch.mass == run.values["mass_error"] and faults.mismatch.inertia == run.values["inertia_error"]
    assert (faults.noise.position, faults.noise.attitude) == (0.01, 0.01745)
    assert list(faults.impulse.impulse) == run.values["impulse"] and faults.impulse.every == 20.0
    assert faults.seed == run.seed                                      # seed_fields: each run its own stream
    severity = plan(SweepSpec.load("two_part_mismatch_severity"))
    low = next(severity.runs())                                         # severity 0.25 scales the noise too
    assert low.values["severity"] == 0.25 and low.values["position_noise"] == pytest.approx(0.0025)


def test_run_count_is_cells_times_draws_times_repeats():
    spec = SweepSpec.from_dict({**BASE, "grid": {"controller": ["lqr", "nmpc"], "parts": [1, 2, 3]}, "repeat": 2,
                                "sample": {"count": 5, "factors": {"payload_mass": {"uniform": [0.5, 1.5]}}}})
    assert (spec.cells, spec.run_count) == (6, 60)


def test_distributions_draw_within_their_definition():
    rng = np.random.default_rng(0)
    u = [Distribution(uniform=(-0.2, 0.2)).draw(rng) for _ in range(200)]
    n = Distribution(integers=(1, 3)).draw
    ints = {n(rng) for _ in range(200)}
    c = {Distribution(choice=["a", "b"]).draw(rng) for _ in range(50)}
    v = Distribution(normal=(0.0, 0.01), size=3).draw(rng)
    assert all(-0.2 <= x <= 0.2 for x in u) and all(isinstance(x, float) for x in u)
    assert ints == {1, 2, 3} and all(isinstance(x, int) for x in ints)
    assert c == {"a", "b"}
    assert isinstance(v, list) and len(v) == 3 and all(isinstance(x, float) for x in v)


BAD = [
    ({"bogus": 1}, "bogus"),
    ({"kind": "walk"}, "kind"),
    ({"name": "has space"}, "name"),
    ({"repeat": 0}, "repeat"),
    ({"grid": {"controller": []}}, "grid.controller"),
    ({"grid": {"controller": ["lqr", "lqr"]}}, "grid.controller[1]"),
    ({"sample": {"count": 2, "factors": {}}}, "sample.factors"),
    ({"sample": {"count": 2, "factors": {"x.y": {"uniform": [1, 0]}}}}, "sample.factors.x.y"),
    ({"sample": {"count": 2, "factors": {"x.y": {"uniform": [0, 1], "normal": [0, 1]}}}}, "sample.factors.x.y"),
    ({"sample": {"count": 2, "factors": {"x.y": {"normal": [0, -1]}}}}, "sample.factors.x.y.normal[1]"),
    ({"sample": {"count": 2, "factors": {"x.y": {"choice": [1], "size": 2}}}}, "sample.factors.x.y"),
    ({"sample": {"count": 2, "factors": {"x.y": {"uniform": [0, "a"]}}}}, "sample.factors.x.y.uniform[1]"),
    ({"set": {"parts": 2}, "grid": {"parts": [1]}}, "grid.parts"),
    ({"grid": {"parts": [1]}, "sample": {"count": 1, "factors": {"parts": {"integers": [1, 2]}}}},
     "sample.factors.parts"),
    ({"repeat": 1000, "sample": {"count": 1001, "factors": {"x.y": {"uniform": [0, 1]}}}}, "repeat"),
    ({"timeout_s": -1}, "timeout_s"),
    ({"isolate": "thread"}, "isolate"),
    ({"metrics": []}, "metrics"),
]


@pytest.mark.parametrize("change, field", BAD, ids=[b[1] + str(i) for i, b in enumerate(BAD)])
def test_bad_specs_name_the_field(change, field):
    with pytest.raises(SceneError) as exc:
        SweepSpec.from_dict({**BASE, **change}, "spec.yaml")
    assert exc.value.field == field, str(exc.value)
    assert "spec.yaml" in str(exc.value)


def test_base_file_next_to_the_spec_is_found(tmp_path):
    (tmp_path / "mine.yaml").write_text(_scenario_file().read_text())
    (tmp_path / "spec.yaml").write_text(yaml.safe_dump({"name": "s", "base": "mine.yaml"}))
    spec = SweepSpec.load(tmp_path / "spec.yaml")
    assert spec.base == str(tmp_path / "mine.yaml")


def _scenario_file():
    from ompl_lqr import resources

    return resources.scene_file("pyramid_assembly")


def test_unknown_spec_name_lists_the_shipped_ones():
    with pytest.raises(SceneError, match="two_part_seeds"):
        SweepSpec.load("no_such_sweep")


@pytest.mark.parametrize("text, field", [("name: s\nbase: pyramid_assembly\ngrid: {controller: [lqr, nope]}\n",
                                          "grid.controller[1]"),
                                         ("name: s\nbase: no_such_scenario\n", "base"),
                                         ("- a list\n", "spec")])
def test_cli_bad_spec_is_one_line_exit_2(tmp_path, capsys, text, field):
    path = tmp_path / "spec.yaml"
    path.write_text(text)
    assert cli.main(["sweep", str(path), "--dry-run", "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "Traceback" not in err and f"error: {field}:" in err, err
