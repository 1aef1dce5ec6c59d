"""``ompl-lqr track``: flies a small trajectory file and writes the log, summary and plot."""
from __future__ import annotations

import argparse
import json

import numpy as np
import pytest

from ompl_lqr.commands import track
from ompl_lqr.control.reference import rest_to_rest_reference
from ompl_lqr.control.simulator import SimulationLog
from ompl_lqr.errors import InputError
from ompl_lqr.trajectory import Trajectory


def run_track(argv: list[str]) -> int:
    """The command's own parser and run() (the CLI adds --seed, -v/-q and maps typed errors to exit 2)."""
    parser = argparse.ArgumentParser()
    parser.add_argument("--seed", type=int, default=1)
    track.add_arguments(parser)
    return track.run(parser.parse_args(argv))


@pytest.fixture
def trajectory_file(astrobee, tmp_path):
    goal = astrobee.hover_state((0.3, 0.1, 0.0), (0.0, 0.0, 0.2), (0.5, 0.0))
    ref = rest_to_rest_reference(astrobee, astrobee.hover_state(), goal, 5.0, 0.1)
    ref.meta["robot"] = "astrobee_arm"
    return ref.save(tmp_path / "ref.npz")


@pytest.mark.parametrize("controller", ["lqr", "ltv-mpc"])
def test_track_writes_its_files(trajectory_file, tmp_path, controller, capsys):
    out = tmp_path / controller
    assert run_track(["--trajectory", str(trajectory_file), "--controller", controller, "--out", str(out),
                      "--settle", "1", "--scene", "none"]) == 0
    for name in ("flown.npz", "flown_log.npz", "flown_summary.json", "tracking.png"):
        assert (out / name).stat().st_size > 0, name
    flown = Trajectory.load(out / "flown.npz")
    assert flown.kind == "flown" and np.isclose(flown.t[-1], 6.0)
    summary = json.loads((out / "flown_summary.json").read_text())
    assert summary["status_counts"] == {"ok": 60} and summary["position_error_m"]["max"] < 0.01
    assert SimulationLog.load(out / "flown_log.npz").steps == 60
    assert "position error rms" in capsys.readouterr().out


def test_base_only_reference_gets_arm_targets(astrobee, tmp_path):
    ref = rest_to_rest_reference(astrobee, astrobee.hover_state(), astrobee.hover_state((0.2, 0, 0)), 2.0, 0.1)
    base = Trajectory(ref.t, ref.x[:, astrobee.layout.base_states], ref.u[:, :6], {"kind": "retimed"})
    path = base.save(tmp_path / "base.npz")
    out = tmp_path / "out"
    assert run_track(["--trajectory", str(path), "--controller", "lqr", "--out", str(out), "--joints", "0.3,0",
                      "--settle", "3"]) == 0
    flown = Trajectory.load(out / "flown.npz")
    assert abs(flown.x[-1, astrobee.layout.joints][0] - 0.3) < 0.02


def test_unknown_controller_lists_the_available_ones(trajectory_file, tmp_path):
    with pytest.raises(InputError, match="unknown controller; available: .*lqr.*ltv-mpc"):
        run_track(["--trajectory", str(trajectory_file), "--controller", "pid", "--out", str(tmp_path / "x")])
    assert not (tmp_path / "x").exists()


def test_bad_inputs_are_typed_errors(astrobee, tmp_path, trajectory_file):
    path = Trajectory(np.arange(3.0), np.zeros((3, 16)), np.zeros((3, 8)), {"kind": "smoothed"}).save(tmp_path / "p.npz")
    with pytest.raises(InputError, match="re-time"):
        run_track(["--trajectory", str(path), "--out", str(tmp_path / "x")])
    with pytest.raises(InputError, match="--disturbance"):
        run_track(["--trajectory", str(trajectory_file), "--disturbance", "1,2", "--out", str(tmp_path / "x")])
    with pytest.raises(InputError, match="trajectory file"):
        run_track(["--trajectory", str(tmp_path / "missing.npz"), "--out", str(tmp_path / "x")])


def test_track_example_runs(monkeypatch, tmp_path, capsys):
    import runpy
    from pathlib import Path

    monkeypatch.chdir(tmp_path)
    runpy.run_path(str(Path(__file__).resolve().parent.parent / "docs" / "examples" / "track_reference.py"),
                   run_name="__main__")
    out = capsys.readouterr().out
    assert "lqr" in out and "ltv-mpc" in out and (tmp_path / "track_example" / "flown_summary.json").is_file()


def test_an_approximate_reference_flies_only_when_accepted(trajectory_file, tmp_path):
    ref = Trajectory.load(trajectory_file)
    ref.meta.update(approximate=True, goal_distance_m=0.8)
    path = ref.save(tmp_path / "approx.npz")
    with pytest.raises(InputError, match="only approximately .*0.800 m"):
        run_track(["--trajectory", str(path), "--controller", "lqr", "--out", str(tmp_path / "no")])
    assert not (tmp_path / "no").exists()
    assert run_track(["--trajectory", str(path), "--controller", "lqr", "--accept-approximate",
                      "--settle", "0", "--out", str(tmp_path / "yes")]) == 0


def test_the_flight_length_is_bounded_before_any_work(trajectory_file, tmp_path):
    ref = Trajectory.load(trajectory_file)
    long = Trajectory(ref.t * 1e6, ref.x, ref.u, ref.meta).save(tmp_path / "long.npz")   # ~5e6 s
    with pytest.raises(InputError, match="controller steps, more than the 1000000 allowed"):
        run_track(["--trajectory", str(long), "--out", str(tmp_path / "x")])


def test_track_injects_the_faults_its_flags_name(trajectory_file, tmp_path, capsys):
    out = tmp_path / "faults"
    assert run_track(["--trajectory", str(trajectory_file), "--controller", "ltv-mpc", "--out", str(out),
                      "--settle", "0", "--scene", "none", "--solver-fault", "infeasible@3,4", "--degrade", "2.0:0.5",
                      "--mismatch", "0.2,-0.2", "--payload", "1.0", "--unknown-payload",
                      "--impulse", "1.0:0.05,0,0"]) == 0
    log = SimulationLog.load(out / "flown_log.npz")
    assert [k for k, f in enumerate(log.flags) if "injected_infeasible" in f] == [3, 4]
    assert [k for k, f in enumerate(log.flags) if "injected_impulse" in f] == [10]
    assert all("actuator_degraded" in f for f in log.flags[20:]) and not any("actuator_degraded" in f for f in log.flags[:20])
    summary = json.loads((out / "flown_summary.json").read_text())
    assert summary["faults"]["mismatch"] == {"mass": 0.2, "inertia": -0.2, "payload_known": False}
    assert summary["realtime"]["delay"] == "fixed 100 ms (one step late)" and summary["realtime"]["deadline_ms"] == 100.0
    text = capsys.readouterr().out
    assert "real time: delay fixed 100 ms" in text and "injected:" in text


@pytest.mark.parametrize("flag, value, field", [
    ("--solver-fault", "segfault:0.1", "faults.solver.kind"),
    ("--solver-fault", "nan", "--solver-fault"),
    ("--solver-fault", "nan:2", "faults.solver.probability"),
    ("--degrade", "1.0:1.5", "faults.actuator.scale"),
    ("--degrade", "soon", "--degrade"),
    ("--mismatch", "-1.5", "faults.mismatch.mass"),
    ("--impulse", "1.0:0.1,0", "--impulse"),
    ("--delay", "later", "--delay"),
])
def test_bad_fault_and_realtime_flags_name_the_field(trajectory_file, tmp_path, flag, value, field):
    with pytest.raises(InputError, match=field):
        run_track(["--trajectory", str(trajectory_file), "--out", str(tmp_path), "--scene", "none", flag, value])
