import numpy as np
import pytest

from ompl_lqr.errors import InputError
from ompl_lqr.model.state_map import StateMap
from ompl_lqr.trajectory import Trajectory, untimed_path


def test_roundtrip_and_interpolation(tmp_path):
    t = np.linspace(0, 2, 5)
    traj = Trajectory(t, np.c_[t, 2 * t], np.c_[t], {"kind": "retimed", "state_names": ["a", "b"]})
    path = traj.save(tmp_path / "sub" / "traj.npz")
    back = Trajectory.load(path)
    assert back.kind == "retimed" and back.meta["state_names"] == ["a", "b"]
    assert np.array_equal(back.x, traj.x)
    assert np.allclose(back.state_at(0.25), [0.25, 0.5])
    assert np.allclose(back.input_at(0.6), [0.5])
    assert back.duration == 2.0


def test_bad_trajectories_are_rejected(tmp_path):
    with pytest.raises(InputError, match="increasing"):
        Trajectory([0, 0], np.zeros((2, 1)), np.zeros((2, 1)))
    with pytest.raises(InputError, match="trajectory.x"):
        Trajectory([0, 1], np.zeros((3, 1)), np.zeros((2, 1)))
    (tmp_path / "bad.npz").write_text("nope")
    with pytest.raises(InputError, match="cannot read"):
        Trajectory.load(tmp_path / "bad.npz")


def test_atomic_write_keeps_old_file_on_failure_and_normal_permissions(tmp_path):
    import os
    from ompl_lqr.atomic import atomic_path, write_text
    target = write_text(tmp_path / "r.txt", "old")
    assert oct(os.stat(target).st_mode & 0o777) != oct(0o600)
    with pytest.raises(RuntimeError):
        with atomic_path(target) as tmp:
            tmp.write_text("half")
            raise RuntimeError("crash mid-write")
    assert target.read_text() == "old"
    assert [p.name for p in tmp_path.iterdir()] == ["r.txt"]


def test_untimed_path_has_the_full_state_and_says_what_was_planned(astrobee, tmp_path):
    lay = astrobee.layout
    held = astrobee.hover_state(joints=(0.5, -0.25))
    waypoints = np.arange(3 * 12, dtype=float).reshape(3, 12)
    path = untimed_path(waypoints, StateMap.robot_base(lay, held), "smoothed", {"planner": "x"}, lay)
    back = Trajectory.load(path.save(tmp_path / "smoothed.npz"))
    assert back.kind == "smoothed" and back.meta["planner"] == "x" and back.meta["timing"] == "none (waypoint index)"
    np.testing.assert_array_equal(back.t, [0.0, 1.0, 2.0])
    np.testing.assert_array_equal(back.x[:, lay.base_states], waypoints)
    np.testing.assert_array_equal(back.x[:, lay.joints], np.broadcast_to([0.5, -0.25], (3, 2)))
    np.testing.assert_array_equal(back.u, np.zeros((3, 8)))
    assert back.meta["planned_states"] == lay.base_states.tolist()
    assert back.meta["state_names"] == lay.state_names() and back.meta["input_names"] == lay.input_names()


def test_a_file_with_too_many_samples_is_refused_from_its_header(tmp_path, monkeypatch):
    import ompl_lqr.trajectory as trajectory

    path = Trajectory(np.arange(50.0), np.zeros((50, 2)), np.zeros((50, 1))).save(tmp_path / "t.npz")
    monkeypatch.setattr(trajectory, "MAX_SAMPLES", 49)
    with pytest.raises(InputError, match="50 samples, more than the 49 allowed"):
        Trajectory.load(path)


def test_a_full_disk_is_a_typed_error_naming_the_file(tmp_path, monkeypatch):
    import errno

    from ompl_lqr.errors import OutputError

    def full(*args, **kwargs):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(np, "savez_compressed", full)
    with pytest.raises(OutputError, match="cannot write it \\(No space left on device\\)") as err:
        Trajectory(np.arange(2.0), np.zeros((2, 1)), np.zeros((2, 1))).save(tmp_path / "t.npz")
    assert err.value.value == str(tmp_path / "t.npz")
    assert list(tmp_path.iterdir()) == []          # no temporary file left behind
