"""OMPL benchmark logs (bench/arena_log.py): a log OMPL wrote reads and writes back unchanged;
added run attributes, progress rows and settings come out of ``readBenchmarkLog`` as columns and
rows of the Planner Arena database."""
from __future__ import annotations

import sqlite3

import pytest

from ompl_lqr.bench import arena_log
from ompl_lqr.errors import OmplLqrError

from _planning_world import problem


@pytest.fixture(scope="module")
def log_file(tmp_path_factory):
    from ompl import tools as ot

    pr = problem()
    b = ot.Benchmark(pr.ss, "arena")
    b.addPlanner(pr.make_planner("rrtconnect"))
    b.addPlanner(pr.make_planner("rrtstar"))
    b.benchmark(ot.Request(maxTime=0.1, maxMem=4096.0, runCount=2, timeBetweenUpdates=0.05, displayProgress=False,
                           saveConsoleOutput=False, simplify=False))
    path = tmp_path_factory.mktemp("log") / "arena.log"
    assert b.saveResultsToFile(str(path))
    return path


def test_roundtrip_is_identical(log_file, tmp_path):
    doc = arena_log.read_log(log_file)
    assert [b.name for b in doc.planners] == ["geometric_rrtconnect", "geometric_rrtstar"]
    assert all(len(b.runs) == 2 and len(b.runs[0]) == len(b.properties) for b in doc.planners)
    assert not doc.planners[0].progress_properties and doc.planners[1].progress_properties
    out = arena_log.write_log(doc, tmp_path / "copy.log")
    assert out.read_text() == log_file.read_text()


def test_added_rows_reach_the_database(log_file, tmp_path):
    from ompl.tools import readBenchmarkLog

    doc = arena_log.read_log(log_file)
    block = doc.block("geometric_rrtconnect")
    arena_log.add_run_attributes(block, [("flown lqr cost", "REAL"), ("flown success", "BOOLEAN"), ("time", "REAL")],
                                 [{"flown lqr cost": 1.5, "flown success": True}, {"flown lqr cost": float("inf")}])
    arena_log.add_progress(block, [("best cost", "REAL"), ("time", "REAL")],
                           [[{"best cost": None, "time": 0.05}, {"best cost": 3.0, "time": 0.1}], []])
    arena_log.add_settings(block, {"alpha": 0.5})
    with pytest.raises(OmplLqrError, match="already has progress"):
        arena_log.add_progress(doc.block("geometric_rrtstar"), [("time", "REAL")], [[], []])
    with pytest.raises(OmplLqrError, match="1 rows"):
        arena_log.add_run_attributes(block, [("x", "REAL")], [{}])
    path = arena_log.write_log(doc, tmp_path / "added.log")
    db = tmp_path / "b.db"
    readBenchmarkLog(str(db), [str(path)], False)
    con = sqlite3.connect(str(db))
    rows = con.execute("SELECT runs.flown_lqr_cost, runs.flown_success, runs.time FROM runs JOIN plannerConfigs "
                       "ON runs.plannerid = plannerConfigs.id WHERE plannerConfigs.name = 'geometric_rrtconnect' "
                       "ORDER BY runs.id").fetchall()
    assert [r[:2] for r in rows] == [(1.5, 1), (None, None)] and all(r[2] > 0 for r in rows)   # time kept OMPL's
    prog = con.execute("SELECT progress.time, progress.best_cost FROM progress JOIN runs ON progress.runid = runs.id "
                       "JOIN plannerConfigs ON runs.plannerid = plannerConfigs.id "
                       "WHERE plannerConfigs.name = 'geometric_rrtconnect' ORDER BY progress.time").fetchall()
    assert prog == [(0.05, None), (0.1, 3.0)]
    settings = con.execute("SELECT settings FROM plannerConfigs WHERE name = 'geometric_rrtconnect'").fetchone()[0]
    assert "alpha = 0.5" in settings
    con.close()


def test_not_a_log(tmp_path):
    p = tmp_path / "x.log"
    p.write_text("hello\n")
    with pytest.raises(OmplLqrError, match="not an OMPL benchmark log"):
        arena_log.read_log(p)


def test_merged_log_holds_every_part_s_runs_in_order(log_file, tmp_path):
    from ompl.tools import readBenchmarkLog

    doc = arena_log.read_log(log_file)
    parts = []
    for k in range(2):          # two one-run logs, as two benchmark workers write them
        one = arena_log.read_log(log_file)
        for block in one.planners:
            block.runs = [block.runs[k]]
            block.progress = [block.progress[k]] if block.progress else []
        one.header = [line.replace("2 runs per planner", "1 runs per planner") for line in one.header]
        parts.append(arena_log.write_log(one, tmp_path / f"part{k}.log"))
    merged = arena_log.read_log(arena_log.merge_logs(parts, tmp_path / "merged.log"))
    assert [(b.name, b.common, b.properties, b.runs, b.progress) for b in merged.planners] == \
        [(b.name, b.common, b.properties, b.runs, b.progress) for b in doc.planners]
    assert "2 runs per planner" in merged.header
    db = tmp_path / "merged.db"
    readBenchmarkLog(str(db), [str(tmp_path / "merged.log")], False)
    con = sqlite3.connect(str(db))
    assert con.execute("SELECT count(*) FROM runs").fetchone()[0] == 4
    assert con.execute("SELECT runcount FROM experiments").fetchone()[0] == 2
    con.close()

    other = arena_log.read_log(parts[1])
    other.planners = other.planners[:1]
    other.header = [line.replace("2 planners", "1 planners") for line in other.header]
    arena_log.write_log(other, tmp_path / "other.log")
    with pytest.raises(OmplLqrError, match="differ"):
        arena_log.merge_logs([parts[0], tmp_path / "other.log"], tmp_path / "bad.log")
