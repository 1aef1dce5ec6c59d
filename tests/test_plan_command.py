"""``ompl-lqr plan`` on a small scene writes every promised file, atomically, and keeps finished
steps when a later one fails."""
from __future__ import annotations

import json

import numpy as np
import pytest
import yaml

from ompl_lqr.cli import main
from ompl_lqr.trajectory import Trajectory

SMALL_SCENE = {
    "name": "small_test",
    "robot": "astrobee_arm",
    "bounds": {"position": {"low": [-0.5, -1.0, -0.5], "high": [2.0, 1.0, 0.5]},
               "attitude": {"low": [-0.5, -0.5, -0.5], "high": [0.5, 0.5, 0.5]},
               "velocity": 0.2, "attitude_rate": 0.17},
    "start": {"position": [0.0, 0.0, 0.0], "attitude": [0, 0, 0]},
    "goal": {"position": [1.5, 0.0, 0.0], "attitude": [0, 0, 0], "tolerance": 0.1},
    "robot_radius": 0.25,
    "obstacles": {"ellipsoids": [{"name": "part", "center": [0.75, 0.0, 0.0], "semi_axes": [0.1, 0.1, 0.1]}]},
}


@pytest.fixture
def scene_file(tmp_path):
    path = tmp_path / "small_test.yaml"
    path.write_text(yaml.safe_dump(SMALL_SCENE))
    return path


EXPECTED = ["path.npz", "smoothed.npz", "retimed.npz", "summary.json", "fig5_path_vs_smoothed.png",
            "fig6_retimed_vs_smoothed.png"]


def test_plan_writes_every_file(scene_file, tmp_path):
    out = tmp_path / "out"
    rc = main(["plan", "--scene", str(scene_file), "--planner", "rrtconnect", "--time", "0.5", "--out", str(out)])
    assert rc == 0
    for name in EXPECTED:
        assert (out / name).is_file() and (out / name).stat().st_size > 0, name
    assert not [p for p in out.iterdir() if p.name.startswith(".")]      # no temporary files left
    s = json.loads((out / "summary.json").read_text())
    assert s["steps_done"] == ["plan", "smooth", "retime", "plot"]
    for key in ("planning_time", "tree_size", "path_cost", "smoothing_length_gain", "settling_time",
                "min_clearance", "lqr_cost", "control_effort"):
        assert key in s, key
    assert s["min_clearance"] >= 0.0
    kinds = {n: Trajectory.load(out / n).kind for n in ("path.npz", "smoothed.npz", "retimed.npz")}
    assert kinds == {"path.npz": "planned", "smoothed.npz": "smoothed", "retimed.npz": "retimed"}
    rt = Trajectory.load(out / "retimed.npz")
    assert np.all(np.diff(rt.t) > 0) and rt.x.shape[1] == 16
    np.testing.assert_allclose(rt.x[-1, :3], Trajectory.load(out / "smoothed.npz").x[-1, :3], atol=5e-3)
    assert s["settling_time"] == pytest.approx(rt.meta["settling_time"])
    # one convention for every file of the run: full states and inputs, the planned indices in meta
    for name in ("path.npz", "smoothed.npz"):
        traj = Trajectory.load(out / name)
        assert traj.x.shape[1] == 16 and traj.u.shape[1] == 8 and len(traj.meta["state_names"]) == 16
        assert traj.meta["planned_states"] == list(range(6)) + list(range(8, 14))
        assert traj.meta["timing"] == "none (waypoint index)" and np.array_equal(traj.t, np.arange(len(traj)))
        np.testing.assert_array_equal(traj.x[:, [6, 7, 14, 15]], 0.0)      # the arm held at the start's joints


def test_plan_keeps_finished_steps_when_a_later_one_fails(scene_file, tmp_path, monkeypatch):
    import ompl_lqr.viz.planning_plots as plots

    def broken(*args, **kwargs):
        from ompl_lqr.errors import OmplLqrError
        raise OmplLqrError("plotting failed on purpose")

    monkeypatch.setattr(plots, "plot_path_vs_smoothed", broken)
    out = tmp_path / "out"
    rc = main(["plan", "--scene", str(scene_file), "--planner", "rrtconnect", "--time", "0.3", "--out", str(out)])
    assert rc == 2
    s = json.loads((out / "summary.json").read_text())
    assert s["steps_done"] == ["plan", "smooth", "retime"] and "on purpose" in s["error"]
    assert (out / "retimed.npz").is_file() and not (out / "fig5_path_vs_smoothed.png").exists()


def test_plan_unknown_scene_is_a_typed_error(tmp_path, capsys):
    assert main(["plan", "--scene", "no_such_scene", "--out", str(tmp_path / "o")]) == 2
    assert "no_such_scene" in capsys.readouterr().err


WALLED = {**SMALL_SCENE, "name": "walled_in",
          "obstacles": {"meshes": [{"name": "wall", "box": [0.2, 3.0, 3.0], "center": [0.75, 0.0, 0.0]}]}}


def test_an_approximate_path_is_an_error_unless_accepted(tmp_path, capsys):
    """The goal lies behind a wall spanning the bounds: RRT* ends short of it. That must not look
    like success (exit 0 and a re-timed trajectory ending far from the goal)."""
    scene = tmp_path / "walled_in.yaml"
    scene.write_text(yaml.safe_dump(WALLED))
    out = tmp_path / "refused"
    assert main(["plan", "--scene", str(scene), "--planner", "rrtstar", "--time", "0.3", "--out", str(out)]) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and "only an approximate path" in lines[0]
    left = float(lines[0].split(" ends ")[1].split(" m ")[0])
    assert left > 0.3                                   # the wall is 0.2 m thick plus the robot's 0.25 m ball
    s = json.loads((out / "summary.json").read_text())
    assert s["exact"] is False and s["goal_distance_m"] == pytest.approx(left, abs=1e-3) and "approximate" in s["error"]
    assert not (out / "path.npz").exists()

    kept = tmp_path / "kept"
    assert main(["plan", "--scene", str(scene), "--planner", "rrtstar", "--time", "0.3", "--out", str(kept),
                 "--accept-approximate"]) == 0
    for name in ("path.npz", "smoothed.npz", "retimed.npz"):
        meta = Trajectory.load(kept / name).meta
        assert meta["approximate"] is True and meta["goal_distance_m"] > 0.3


def test_start_equal_to_goal_says_so_before_planning(tmp_path, capsys):
    doc = {**SMALL_SCENE, "goal": {**SMALL_SCENE["goal"], "position": SMALL_SCENE["start"]["position"]}}
    scene = tmp_path / "same.yaml"
    scene.write_text(yaml.safe_dump(doc))
    assert main(["plan", "--scene", str(scene), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "goal.position" in err and "nothing to plan" in err and "expected a path" not in err
    assert not (tmp_path / "o").exists()
