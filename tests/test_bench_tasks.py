"""``ompl-lqr bench --workers 2``: the runs spread over two Ray workers give the Planner Arena
database a serial bench gives, apart from timings and host fields (iteration budget for LQR-RRT*,
RRT-Connect ends by itself), and every run is a fork of its worker."""
from __future__ import annotations

import json
import re
import sqlite3

import pytest
import yaml

from ompl_lqr.bench.tasks import BenchTask, BenchWorker
from ompl_lqr.cli import main
from ompl_lqr.errors import OmplLqrError

from test_plan_command import SMALL_SCENE

TIMING = {"id", "experimentid", "plannerid", "runid", "time", "memory", "postprocess_seconds",   # runs, progress
          "totaltime", "hostname", "cpuinfo", "date"}                                          # experiments


def _setup(text: str) -> str:
    """An experiment's setup text without what depends on the process or the clock (addresses,
    sampling speeds, the space's name: OMPL numbers the spaces a process made)."""
    text = re.sub(r"0x[0-9a-f]+", "0x", re.sub(r"RealVectorSpace\d+", "RealVectorSpace", text))
    return "\n".join(line for line in text.splitlines() if "per second" not in line)


def _content(db) -> dict:
    con = sqlite3.connect(str(db))
    con.row_factory = sqlite3.Row
    try:
        experiments = {r["id"]: r["name"] for r in con.execute("SELECT id, name FROM experiments")}
        planners = {r["id"]: r["name"] for r in con.execute("SELECT id, name FROM plannerConfigs")}
        rows = [{k: _setup(r[k]) if k == "setup" else r[k] for k in r.keys() if k not in TIMING}
                for r in con.execute("SELECT * FROM experiments")]
        out = {"experiments": sorted(rows, key=lambda r: r["name"]),
               "planners": sorted(tuple(r) for r in con.execute("SELECT name, settings FROM plannerConfigs"))}
        runs = []
        for r in con.execute("SELECT * FROM runs ORDER BY id"):
            last = con.execute("SELECT * FROM progress WHERE runid = ? ORDER BY time DESC LIMIT 1", (r["id"],)).fetchone()
            runs.append({"experiment": experiments[r["experimentid"]], "planner": planners[r["plannerid"]],
                         **{k: r[k] for k in r.keys() if k not in TIMING},
                         "last progress": None if last is None else {k: last[k] for k in last.keys() if k not in TIMING}})
        out["runs"] = sorted(runs, key=lambda r: (r["experiment"], r["planner"]))
        return out
    finally:
        con.close()


@pytest.fixture(scope="module")
def scene(tmp_path_factory):
    path = tmp_path_factory.mktemp("scene") / "small_test.yaml"
    path.write_text(yaml.safe_dump(SMALL_SCENE))
    return path


def _bench(scene, out, *extra):
    assert main(["bench", "--scenes", str(scene), "--planners", "lqr_rrtstar", "rrtconnect", "--runs", "2",
                 "--iterations", "150", "--time", "60", "--out", str(out), *extra]) == 0
    return json.loads((out / "summary.json").read_text())


@pytest.mark.slow
def test_ray_bench_database_equals_the_serial_one(scene, tmp_path):
    serial = _bench(scene, tmp_path / "serial")
    ray = _bench(scene, tmp_path / "ray", "--workers", "2")
    assert (serial["executor"], ray["executor"], ray["workers"]) == ("serial", "ray", 2)
    assert len(ray["runs_per_worker"]) == 2 and sum(ray["runs_per_worker"]) == 4     # both workers ran runs
    a, b = _content(tmp_path / "serial" / "benchmark.db"), _content(tmp_path / "ray" / "benchmark.db")
    assert len(a["runs"]) == 4 and all(r["status"] == 6 for r in a["runs"])    # every run exact
    ours = [r for r in a["runs"] if r["planner"] == "geometric_lqr_rrtstar"]
    assert [r["iterations"] for r in ours] == [150, 150]                         # the budget ended them
    assert ours[0]["best_cost"] != ours[1]["best_cost"]                          # two runs, two seeds
    assert a == b
    for out in ("serial", "ray"):     # each run's own log, merged into one per experiment and planner
        assert len(list((tmp_path / out / "run_logs" / "small_test-lqr-lqr_rrtstar").glob("run_*.log"))) == 2
        assert "2 runs per planner" in (tmp_path / out / "small_test-lqr-lqr_rrtstar.log").read_text()


def test_a_run_that_fails_names_itself():
    task = BenchTask("no_such_scene", "motion", "lqr", "lqr_rrtstar", 3, 1, 1.0, None)
    with pytest.raises(OmplLqrError, match="no_such_scene motion lqr_rrtstar run 3"):
        BenchWorker().run(task)


def test_an_address_nothing_answers_is_refused_before_any_run(scene, tmp_path, capsys):
    assert main(["bench", "--scenes", str(scene), "--planners", "rrtconnect", "--runs", "1",
                 "--address", "127.0.0.1:1", "--out", str(tmp_path / "b")]) == 2
    assert "--address: nothing answers there" in capsys.readouterr().err
    assert not (tmp_path / "b" / "benchmark.db").exists()
