"""bench-mpc: the fixed run, the table and the JSON (a few steps, interpreted models)."""
from __future__ import annotations

import argparse
import json

import numpy as np
import pytest

from ompl_lqr.bench import mpc
from ompl_lqr.commands import bench_mpc
from ompl_lqr.errors import InputError


def test_reference_passes_five_keepouts_and_is_dynamically_consistent(astrobee):
    ref, keep = mpc.reference(astrobee), mpc.keepouts()
    assert len(keep) == 5 and ref.kind == "retimed"
    assert ref.duration == pytest.approx(mpc.DURATION)
    closest = keep.values(ref.x[:, :3]).min(axis=0) + 1.0       # min (p-c)'P(p-c) per obstacle
    assert np.count_nonzero(closest < 1.0) == 4 and np.all(closest < 1.2)
    np.testing.assert_allclose(ref.x[:, astrobee.layout.joints], mpc.GRASP)
    # the inputs realise the motion: f(x, u) matches the finite-difference derivative of x
    k = 150
    xdot = (ref.x[k + 1] - ref.x[k - 1]) / (ref.t[k + 1] - ref.t[k - 1])
    np.testing.assert_allclose(astrobee.f(ref.x[k], ref.u[k]), xdot, atol=2e-3)


def test_benchmark_table_and_json(astrobee, tmp_path):
    labels = ["ipopt-ss", "panoc-ss", "rti", "lqr"]
    settings = {label: {"compiled": False} for label in labels if label != "lqr"}
    results = mpc.run_benchmark(astrobee, labels, steps=4, settings=settings)
    paths = mpc.write_results(results, tmp_path, 4, command="test")
    doc = json.loads(paths["json"].read_text())
    assert [r["label"] for r in doc["results"]] == labels
    for row in doc["results"]:
        assert row["median_ms"] > 0 and row["p95_ms"] >= row["median_ms"] and row["max_ms"] >= row["p95_ms"]
        assert row["keepout_violated_steps"] == 0 and sum(row["status_counts"].values()) == 4
    assert doc["results"][0]["iterations_mean"] >= 1
    table = paths["markdown"].read_text()
    assert table.count("\n| ") == len(labels) + 1 and "ipopt-ss (`nmpc-ipopt`)" in table


def _command(argv):
    parser = argparse.ArgumentParser()
    bench_mpc.add_arguments(parser)
    return bench_mpc.run(parser.parse_args(argv))


def test_command_writes_outputs(tmp_path, capsys):
    assert _command(["--steps", "2", "--controllers", "lqr,ltv-mpc", "--out", str(tmp_path)]) == 0
    assert (tmp_path / "bench-mpc.md").is_file() and (tmp_path / "bench-mpc.json").is_file()
    assert "ltv-mpc" in capsys.readouterr().out
    with pytest.raises(InputError, match="controllers"):
        _command(["--controllers", "bogus", "--out", str(tmp_path)])


def test_bad_steps_is_a_typed_error(astrobee):
    with pytest.raises(InputError, match="steps"):
        mpc.run_benchmark(astrobee, ["lqr"], steps=500)
