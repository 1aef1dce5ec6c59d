"""End to end: a small sweep of 1-part missions (4 runs), serial and on 2 local Ray workers: the
table, the report, the resume, and serial == Ray row by row apart from the timing columns."""
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
import yaml

from ompl_lqr import cli
from ompl_lqr.errors import InputError
from ompl_lqr.sweep import SweepSpec, read_results, run_sweep
from ompl_lqr.sweep.metrics import metric_names, timing_columns
from ompl_lqr.sweep.results import RESULTS

# LQR-RRT* stops at its first solution and RRT-Connect at its only one, so no run depends on the
# wall clock: its result is a function of its seed (numpy for ours, OMPL's RNG for RRT-Connect).
# Every run also flies with issue 10's faults (plant 10 % heavier than the controller's model, 2 mm /
# 2 mrad state noise from the run's own stream), so the equality covers the noise streams too. The
# controller's wall-clock guard (80 % of the step) is off: under load it binds and the flight differs.
SPEC = {"name": "e2e", "base": "pyramid_assembly", "seed": 11, "repeat": 2, "seed_fields": ["faults.seed"],
        "set": {"parts": 1, "controller": "ltv-mpc", "planner.time_per_leg": 60.0, "mass_error": 0.1,
                "position_noise": 0.002, "attitude_noise": 0.002,
                "controller.realtime.guard": False},    # the iteration caps without the wall-clock guard
        "grid": {"planner": ["rrtconnect", {"case": "lqr_rrtstar_first", "set": {
            "planner": "lqr_rrtstar", "planner.options.params.stop_on_first": True}}]}}


def _rows(out):
    timing = timing_columns("mission")
    return [{k: v for k, v in row.items() if k not in timing} for row in read_results(out).to_pylist()]


@pytest.fixture(scope="module")
def serial(tmp_path_factory):
    out = tmp_path_factory.mktemp("serial")
    outcome = run_sweep(SweepSpec.from_dict(SPEC), out, serial=True, progress=False)
    return out, outcome


@pytest.mark.slow
def test_serial_sweep_writes_the_table_and_the_report(serial):
    out, outcome = serial
    assert (outcome.total, outcome.ran, outcome.skipped, outcome.executor) == (4, 4, 0, "serial")
    table = pq.read_table(out / RESULTS)
    assert table.column("run").to_pylist() == [0, 1, 2, 3]
    assert table.column("planner").to_pylist() == ["rrtconnect"] * 2 + ["lqr_rrtstar_first"] * 2
    assert set(metric_names("mission")) <= set(table.column_names)
    statuses = table.column("status").to_pylist()
    assert set(statuses) <= {"ok", "failed"} and sum(outcome.counts.values()) == 4
    assert all(n > 0 for n in table.column("tree_size").to_pylist())      # every run planned its legs
    assert [s == "ok" for s in statuses] == table.column("success").to_pylist()
    assert len(set(table.column("seed").to_pylist())) == 4
    report = (out / "report.md").read_text()
    assert "**4 runs**" in report and (out / "figures" / "success_by_factor.png").is_file()
    assert yaml.safe_load((out / "spec.yaml").read_text())["name"] == "e2e"


@pytest.mark.slow
def test_ray_sweep_equals_the_serial_one_and_resume_reruns_only_what_is_missing(serial, tmp_path, capsys):
    out_serial, _ = serial
    out = tmp_path / "ray"
    spec = tmp_path / "spec.yaml"
    spec.write_text(yaml.safe_dump(SPEC))
    assert cli.main(["sweep", str(spec), "--workers", "2", "--out", str(out), "--no-progress"]) == 0
    assert "on 2 ray worker(s)" in capsys.readouterr().out
    ray_rows = read_results(out).to_pylist()
    assert len({row["worker"] for row in ray_rows}) == 2            # both workers ran runs
    assert _rows(out) == _rows(out_serial)                         # identical apart from timing columns

    # a killed sweep: drop run 2's row and mark run 1 as an error; --resume runs exactly those two
    table = pq.read_table(out / RESULTS)
    keep = [i for i, r in enumerate(table.column("run").to_pylist()) if r != 2]
    table = table.take(keep).to_pylist()
    table[1]["status"], table[1]["message"] = "error", "the worker died"
    pq.write_table(pa.Table.from_pylist(table, schema=read_results(out).schema), out / RESULTS)
    outcome = run_sweep(SweepSpec.from_dict(SPEC), out, serial=True, resume=True, progress=False, report=False)
    assert (outcome.ran, outcome.skipped) == (2, 2)
    assert _rows(out) == _rows(out_serial)


@pytest.mark.slow
def test_a_folder_with_results_needs_resume_and_the_same_spec(serial):
    out, _ = serial
    with pytest.raises(InputError, match="--resume"):
        run_sweep(SweepSpec.from_dict(SPEC), out, serial=True, progress=False)
    changed = {**SPEC, "seed": 12}
    with pytest.raises(InputError, match="changed"):
        run_sweep(SweepSpec.from_dict(changed), out, serial=True, resume=True, progress=False)
    outcome = run_sweep(SweepSpec.from_dict(SPEC), out, serial=True, resume=True, progress=False, report=False)
    assert (outcome.ran, outcome.skipped) == (0, 4)


def test_resume_reads_the_stored_documents_through_todays_schema(serial):
    """A field added to the scenario schema since the sweep started (stored base.yaml without it,
    today's default) is no change; a changed value in the stored base is."""
    out, _ = serial
    base = yaml.safe_load((out / "base.yaml").read_text())
    original = (out / "base.yaml").read_text()
    try:
        older = {k: v for k, v in base.items() if k != "events"}          # a field added later
        older["controller"] = {k: v for k, v in base["controller"].items() if k != "realtime"}
        (out / "base.yaml").write_text(yaml.safe_dump(older, sort_keys=False))
        outcome = run_sweep(SweepSpec.from_dict(SPEC), out, serial=True, resume=True, progress=False, report=False)
        assert (outcome.ran, outcome.skipped) == (0, 4)
        other = {**base, "planner": {**base["planner"], "retries": base["planner"]["retries"] + 1}}
        (out / "base.yaml").write_text(yaml.safe_dump(other, sort_keys=False))
        with pytest.raises(InputError, match="changed"):
            run_sweep(SweepSpec.from_dict(SPEC), out, serial=True, resume=True, progress=False, report=False)
    finally:
        (out / "base.yaml").write_text(original)
