"""The Parquet results table: types, one part per run, compaction, re-runs replacing rows."""
import pyarrow.parquet as pq
import pytest

from ompl_lqr.sweep import results as rs


@pytest.mark.parametrize("values, kind", [([True, False], "bool"), ([1, 2, None], "int"), ([1, 2.5], "float"),
                                          (["a", "b"], "str"), ([[1, 2], [3.5]], "floats"),
                                          ([{"a": 1}, {"a": 2}], "json"), ([1, "a"], "json"), ([True, 1], "json")])
def test_value_type(values, kind):
    assert rs.value_type(values) == kind


def _table(tmp_path):
    schema = rs.schema("mission", {"controller": "str", "payload_mass": "float", "faults": "json"},
                       metrics=["success", "min_clearance_m", "mpc_solve_times_ms"])
    return rs.ResultsTable(tmp_path, schema)


def _row(run, status="ok", **extra):
    return {"run": run, "seed": 10 + run, "controller": "lqr", "payload_mass": 0.5 * run, "faults": {"k": run},
            "status": status, "message": "", "success": status == "ok", "min_clearance_m": 0.1 * run,
            "mpc_solve_times_ms": [1.0, 2.0 + run], "wall_time_s": 1.0, "worker": "h:1", "ignored": 5, **extra}


def test_rows_are_parts_until_compacted_then_one_sorted_file(tmp_path):
    table = _table(tmp_path)
    for run in (2, 0, 1):
        table.add(_row(run, "failed" if run == 1 else "ok"))
    assert len(list(table.parts.glob("run_*.parquet"))) == 3 and not (tmp_path / rs.RESULTS).exists()
    assert table.finished() == {0: "ok", 1: "failed", 2: "ok"}
    table.compact()
    assert not list(table.parts.glob("run_*.parquet"))
    stored = pq.read_table(tmp_path / rs.RESULTS)
    assert stored.column("run").to_pylist() == [0, 1, 2]
    assert stored.column("faults").to_pylist() == ['{"k": 0}', '{"k": 1}', '{"k": 2}']
    assert stored.column("mpc_solve_times_ms").to_pylist()[2] == [1.0, 4.0]
    assert "ignored" not in stored.column_names and "max_placement_error_m" not in stored.column_names
    assert stored.schema.metadata[b"ompl_lqr.kind"] == b"mission"


def test_a_part_replaces_the_compacted_row_of_its_run(tmp_path):
    table = _table(tmp_path)
    table.add(_row(0, "error", message="the worker died"))
    table.add(_row(1))
    table.compact()
    table.add(_row(0, "ok"))                      # the re-run after --resume
    merged = rs.read_results(tmp_path)
    assert merged.column("run").to_pylist() == [0, 1]
    assert merged.column("status").to_pylist() == ["ok", "ok"]


def test_missing_metrics_are_nulls(tmp_path):
    table = _table(tmp_path)
    table.add({"run": 3, "seed": 1, "status": "timeout", "message": "killed"})
    row = rs.read_results(tmp_path).to_pylist()[0]
    assert row["status"] == "timeout" and row["success"] is None and row["min_clearance_m"] is None


def test_no_rows_is_none(tmp_path):
    assert rs.read_results(tmp_path) is None and _table(tmp_path).compact() is None
