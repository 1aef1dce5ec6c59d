"""A mission's output folder: a killed run is recognisable as stopped, stale temporary files and
an earlier run's legs are cleared before a fresh start, a live run's folder is refused."""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from ompl_lqr.atomic import TEMP_MARK, remove_stale_temps, write_json
from ompl_lqr.commands import assemble as assemble_command
from ompl_lqr.errors import InputError
from ompl_lqr.mission import runstate
from ompl_lqr.mission.assembly import AssemblyMission
from ompl_lqr.mission.scenario import Scenario
from test_assembly import perfect_track, straight_plan

TESTS = Path(__file__).resolve().parent
ROOT = TESTS.parent

# A mission with the stand-in adapters in a child process; it stops for good inside leg 3 (after
# legs 0-2 are on disk) and says so through a marker file, so the parent can SIGKILL it there.
CHILD = """
import sys, time
from pathlib import Path
sys.path[:0] = [{root!r}, {tests!r}]
from test_assembly import perfect_track, straight_plan
from ompl_lqr.mission.assembly import AssemblyMission
from ompl_lqr.mission.scenario import Scenario

out, marker = Path(sys.argv[1]), Path(sys.argv[2])

calls = []

def track(robot, reference, x0, keepouts, settings, **kw):
    calls.append(1)
    if len(calls) == 4:                                # legs 0-2 written, leg 3 flying
        marker.write_text("in leg 3")
        time.sleep(120)
    return perfect_track(robot, reference, x0, keepouts, settings, **kw)

AssemblyMission(Scenario.load().with_overrides(parts=2), out, planner=straight_plan, tracker=track,
                progress=False).run(report=True)
"""


def killed_run(tmp_path, sig=signal.SIGKILL) -> Path:
    """A 2-part stand-in mission sent ``sig`` inside leg 3; returns its output folder."""
    out, marker = tmp_path / "killed", tmp_path / "marker"
    child = subprocess.Popen([sys.executable, "-c", CHILD.format(root=str(ROOT), tests=str(TESTS)), str(out),
                              str(marker)], env={**os.environ, "PYTHONPATH": str(ROOT)})
    try:
        deadline = time.time() + 240
        while not marker.exists():
            assert child.poll() is None, "the mission process ended before it was killed"
            assert time.time() < deadline, "the mission never reached leg 3"
            time.sleep(0.2)
        os.kill(child.pid, sig)
        code = child.wait(30)
        assert code == -signal.SIGKILL if sig == signal.SIGKILL else code != 0
    finally:
        if child.poll() is None:
            child.kill()
    return out


@pytest.mark.slow
def test_sigkilled_mission_reads_as_stopped_and_a_rerun_starts_clean(tmp_path, astrobee, capsys):
    out = killed_run(tmp_path)
    on_disk = json.loads((out / "summary.json").read_text())
    assert on_disk["status"] == "running"                     # nothing could update it ...
    assert runstate.effective_status(on_disk) == "stopped"    # ... but no reader takes it at its word
    assert [leg["status"] for leg in on_disk["legs"]] == ["ok", "ok", "ok"]
    args = _parse(["--status", "--out", str(out)])
    assert assemble_command.run(args) == 1
    line = capsys.readouterr().out
    assert "stopped before finishing" in line and str(on_disk["run"]["pid"]) in line and "--resume" in line
    # a write cut short by the kill leaves a hidden temporary file; the rerun clears it, and the
    # earlier run's legs: only the new run's files remain
    stale = out / "legs" / "01_grasp_part0" / f".flown.npz{TEMP_MARK}x1y2z3.npz"
    stale.write_bytes(b"")
    (out / "legs" / "09_to_printer_part9").mkdir()            # a leg the new run will not fly
    sc = Scenario.load().with_overrides(parts=1)
    result = AssemblyMission(sc, out, robot=astrobee, planner=straight_plan, tracker=perfect_track,
                             progress=False).run()
    assert result.status == "complete"
    assert not list(out.rglob(f".*{TEMP_MARK}*"))
    assert sorted(p.name for p in (out / "legs").iterdir()) == [leg.name for leg in result.legs]
    index = json.loads((out / "index.json").read_text())
    assert [e["name"] for e in index["legs"]] == [leg.name for leg in result.legs]
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "complete" and runstate.effective_status(summary) == "complete"
    assert summary["run"]["pid"] == os.getpid() and "finished_at" in summary["run"]


@pytest.mark.slow
def test_sigterm_interrupts_the_mission_and_says_so(tmp_path):
    out = killed_run(tmp_path, signal.SIGTERM)
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "interrupted" and summary["reason"] == "terminated (SIGTERM)"
    assert [leg["status"] for leg in summary["legs"]] == ["ok", "ok", "ok", "failed"]
    assert summary["legs"][3]["reason"] == "stopped before the leg finished"


def _parse(argv):
    from _assemble_cli import parse_assemble

    return parse_assemble(argv)


def test_effective_status_trusts_only_a_live_process(tmp_path):
    live = runstate.start_run()
    doc = {"status": "running", "run": live}
    assert runstate.effective_status(doc) == "running"          # this process, its run in progress
    runstate.finish_run(live)
    assert runstate.effective_status(doc) == "stopped"          # same process, run over, file says running
    sleeper = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])
    try:
        other = {"status": "running", "run": {"pid": sleeper.pid, "host": live["host"],
                                              "process_start": runstate._process_start(sleeper.pid)}}
        assert runstate.effective_status(other) == "running"
        reused = dict(other, run={**other["run"], "process_start": other["run"]["process_start"] - 1})
        assert runstate.effective_status(reused) == "stopped"     # the pid now names a newer process
        # a live run's folder is refused
        write_json(tmp_path / "summary.json", other)
        with pytest.raises(InputError, match=f"process {sleeper.pid}"):
            runstate.prepare(tmp_path, resume=False)
    finally:
        sleeper.kill()
        sleeper.wait()
    assert runstate.effective_status(other) == "stopped"
    for final in ("complete", "failed", "interrupted"):
        assert runstate.effective_status({"status": final, "run": {"pid": 1}}) == final


def test_prepare_clears_only_what_a_mission_writes(tmp_path):
    (tmp_path / "legs" / "00_to_printer_part0").mkdir(parents=True)
    for name in ("summary.json", "index.json", "report.md", "notes.txt"):
        (tmp_path / name).write_text("{}")
    (tmp_path / f".index.json{TEMP_MARK}abc.json").write_text("")
    assert runstate.prepare(tmp_path, resume=False) is None
    assert sorted(p.name for p in tmp_path.iterdir()) == ["notes.txt"]     # the user's file stays
    with pytest.raises(InputError, match="not a folder"):
        runstate.prepare(tmp_path / "notes.txt", resume=False)


def test_remove_stale_temps_takes_only_temporary_files(tmp_path):
    keep = tmp_path / ".hidden_but_mine"
    keep.write_text("x")
    (tmp_path / "sub").mkdir()
    stale = [tmp_path / f".a.json{TEMP_MARK}q.json", tmp_path / "sub" / f".b.npz{TEMP_MARK}r.npz"]
    for p in stale:
        p.write_text("")
    assert sorted(remove_stale_temps(tmp_path)) == sorted(stale)
    assert keep.exists() and not any(p.exists() for p in stale)
