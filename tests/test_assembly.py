"""The assembly mission: the leg loop with stand-in adapters (fast, exact bookkeeping), and one real
2-part mission end to end (LQR-RRT*, smoothing, LQR re-timing, NMPC) checking its promises."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from ompl_lqr.commands import assemble as assemble_command
from ompl_lqr.errors import PlanningError
from ompl_lqr.mission.assembly import AssemblyMission
from ompl_lqr.mission.legs import PlannedLeg, TrackedLeg, manipulation_reference
from ompl_lqr.mission.report import write_outputs
from ompl_lqr.mission.scenario import Scenario
from ompl_lqr.mission.timeline import CARRIED, PLACED, WAITING
from ompl_lqr.model.state_map import StateMap
from ompl_lqr.trajectory import Trajectory, untimed_path


# ---------------------------------------------------------------------------- stand-ins
def straight_plan(robot, scene, settings, *, seed):
    """A timed move from start to goal (what a planner + re-timer would hand over): straight lines
    via points 0.35 m back (-y) from the start and from the goal, so the arm and the held part clear
    the printer and the parts placed before (far rows first); the arm held at the start's joints."""
    lay = robot.layout
    start, goal = scene.start.state(lay), scene.goal.state(lay)
    goal[lay.joints] = start[lay.joints]
    back = np.zeros(robot.nx)
    back[lay.position] = (0.0, -0.35, 0.0)
    corners = [start, start + back, goal + back, goal]
    pieces = [manipulation_reference(robot, a, b, 2.0, 0.1) for a, b in zip(corners[:-1], corners[1:])]
    t, x, u, ends = pieces[0].t, pieces[0].x, pieces[0].u, [0]
    for piece in pieces[1:]:
        ends.append(len(t) - 1)
        t = np.concatenate([t, t[-1] + piece.t[1:]])
        x, u = np.vstack([x, piece.x[1:]]), np.vstack([u, piece.u[1:]])
    ref = Trajectory(t, x, u, dict(pieces[0].meta))
    base, held = ref.x[:, lay.base_states], StateMap.robot_base(lay, start)
    path = untimed_path(base, held, "planned", layout=lay)
    smooth = untimed_path(base[ends + [len(base) - 1]], held, "smoothed", layout=lay)
    return PlannedLeg(path, smooth, ref, {"planning_time_s": 0.0, "tree_size": 1, "lqr_cost": 1.0,
                                          "smoothing_gain": 0.5, "settling_time_s": 3.0},
                      waypoints=ref.x[[0, -1]], waypoint_times=np.array([0.0, ref.duration]))


def perfect_track(robot, reference, x0, keepouts, settings, *, joint_targets=None, **_):
    """Flies the reference exactly (records the payload so the test can see when it was set)."""
    x = reference.x.copy()
    if joint_targets is not None:
        x[:, robot.layout.joints] = joint_targets
    flown = Trajectory(reference.t, x, reference.u, {"kind": "flown", "payload_seen": robot.payload})
    return TrackedLeg(flown, {"solve_time_ms": {"mean": 1.0, "p95": 2.0, "max": 3.0}, "payload": robot.payload})


@pytest.fixture(scope="module")
def small_scenario():
    return Scenario.load().with_overrides(parts=3)


def test_leg_loop_bookkeeping(tmp_path, astrobee, small_scenario):
    result = AssemblyMission(small_scenario, tmp_path, robot=astrobee, planner=straight_plan,
                             tracker=perfect_track, progress=False).run()
    assert result.status == "complete" and result.parts_placed == 3
    assert [leg.kind for leg in result.legs] == ["to_printer", "grasp", "to_place", "release"] * 3
    assert astrobee.payload == 0.0                                   # released at the end
    mass = small_scenario.part.mass
    assert [leg.tracking["payload"] for leg in result.legs[:4]] == [0.0, 0.0, mass, 0.0]
    # every placed part is a keep-out for every later leg, and only for those
    for leg in result.legs:
        placed_before = {f"part_{p}" for p in range(leg.part)}
        assert {n for n in leg.keepouts if n.startswith("part_")} == placed_before
        assert "printer" in leg.keepouts
    # perfect tracking puts every part exactly on its target
    for leg in result.legs:
        if leg.kind == "to_place":
            assert leg.placement_error_m == pytest.approx(0.0, abs=1e-9)
    # the timeline knows where each part is
    tl = result.timeline
    grasp0 = result.legs[1]
    ee = np.zeros(3)
    assert tl.part_states(grasp0.t0 + 0.1, ee)[0][0] == WAITING
    assert tl.part_states(result.legs[2].t0 + 0.1, ee)[0][0] == CARRIED
    assert tl.part_states(tl.end_time, ee)[0] == (PLACED, pytest.approx(tl.parts[0].placed_at))
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["status"] == "complete" and len(summary["legs"]) == 12


def test_failed_leg_stops_cleanly_with_finished_legs_on_disk(tmp_path, astrobee, small_scenario):
    calls = []

    def failing_second_plan(robot, scene, settings, **kw):
        calls.append(scene.name)
        if len(calls) == 2:
            raise PlanningError("no exact solution in 0.1 s")
        return straight_plan(robot, scene, settings, **kw)

    result = AssemblyMission(small_scenario, tmp_path, robot=astrobee, planner=failing_second_plan,
                             tracker=perfect_track, progress=False).run()
    assert result.status == "failed" and "02_to_place_part0" in result.reason
    assert "no exact solution" in result.legs[-1].reason
    assert [leg.status for leg in result.legs] == ["ok", "ok", "failed"]
    assert astrobee.payload == 0.0
    for leg in result.legs[:2]:
        for path in leg.files.values():
            assert (tmp_path / path).is_file()
    failed = json.loads((tmp_path / "legs" / "02_to_place_part0" / "result.json").read_text())
    assert failed["status"] == "failed" and "no exact solution" in failed["reason"]
    index = json.loads((tmp_path / "index.json").read_text())
    assert [e["name"] for e in index["legs"]] == ["00_to_printer_part0", "01_grasp_part0"]
    outputs = write_outputs(result, astrobee, tmp_path)      # a partial report still renders
    assert "failed" in (tmp_path / outputs["report"]).read_text()


def test_clearance_violation_fails_the_leg(tmp_path, astrobee, small_scenario):
    def through_the_printer(robot, reference, x0, keepouts, settings, *, joint_targets=None, **_):
        tracked = perfect_track(robot, reference, x0, keepouts, settings, joint_targets=joint_targets)
        tracked.flown.x[len(tracked.flown) // 2, :3] = small_scenario.printer.center
        return tracked

    result = AssemblyMission(small_scenario, tmp_path, robot=astrobee, planner=straight_plan,
                             tracker=through_the_printer, progress=False).run()
    assert result.status == "failed"
    leg = result.legs[0]
    assert not leg.clearance["clear"] and leg.clearance["closest_keepout"] == "printer"
    assert leg.clearance["min_clearance_m"] < 0 and "touches keep-out 'printer'" in leg.reason


def test_a_leg_starting_faster_than_the_bounds_plans_from_where_the_robot_is(tmp_path, astrobee, small_scenario):
    """After a grasp of an unknown payload the base may still turn faster than the planning bounds
    (0.27-0.44 rad/s in the issue-11 Monte Carlo): the next leg's scene raises its bounds to cover
    the start instead of refusing it, and says so in the leg's planning record and scene file."""
    yaw_rate = astrobee.layout.attitude_rate.start + 2

    def spinning(robot, reference, x0, keepouts, settings, **kw):
        tracked = perfect_track(robot, reference, x0, keepouts, settings, **kw)
        tracked.flown.x[-1, yaw_rate] = 0.35
        return tracked

    scenario = small_scenario.with_overrides(parts=1)
    result = AssemblyMission(scenario, tmp_path, robot=astrobee, planner=straight_plan,
                             tracker=spinning, progress=False).run()
    assert result.status == "complete", result.reason
    first, to_place = result.legs[0], result.legs[2]
    assert "bounds_raised" not in first.planning                     # started at rest
    assert to_place.planning["bounds_raised"]["attitude_rate"] == pytest.approx([0.1745, 0.1745, 0.3675])
    written = (tmp_path / "legs" / to_place.name / "scene.yaml").read_text()
    assert "0.3675" in written


# ---------------------------------------------------------------------------- the real thing
@pytest.mark.slow
def test_two_part_mission_end_to_end(tmp_path, astrobee):
    """`ompl-lqr assemble --parts 2` on a small budget: every promise checked on the files."""
    from _assemble_cli import parse_assemble

    out = tmp_path / "assemble"
    args = parse_assemble(["--parts", "2", "--time-per-leg", "0.6", "--out", str(out), "--no-progress", "-q"], seed=3)
    rc = assemble_command.run(args)
    summary = json.loads((out / "summary.json").read_text())
    assert rc == 0, summary["reason"]
    assert summary["status"] == "complete" and summary["parts_placed"] == 2
    tol = summary["placement_tolerance_m"]
    sc = Scenario.load().with_overrides(parts=2)
    targets = sc.targets()
    for leg in summary["legs"]:
        assert leg["status"] == "ok"
        assert leg["clearance"]["clear"] and leg["clearance"]["min_clearance_m"] > 0
        if leg["kind"] == "to_place":
            assert leg["placement_error_m"] <= tol
            flown = Trajectory.load(out / leg["files"]["flown"])
            ee = astrobee.end_effector_position(flown.x[-1])
            assert np.linalg.norm(ee - targets[leg["part"]]) == pytest.approx(leg["placement_error_m"], abs=1e-9)
            retimed = Trajectory.load(out / leg["files"]["retimed"])      # the arm is held, not planned
            place = sc.tasks(astrobee)[leg["part"]].place_state
            assert np.linalg.norm(retimed.x[-1, :3] - place[:3]) < 0.01    # the reference ends on the goal itself
            np.testing.assert_allclose(retimed.x[:, astrobee.layout.joints], np.broadcast_to(sc.arm.grasp, (len(retimed), 2)),
                                       atol=0.02)
        if leg["kind"] in ("to_printer", "to_place"):
            assert leg["planning"]["tree_size"] > 0 and np.isfinite(leg["planning"]["settling_time_s"])
            assert leg["tracking"]["solve_time_ms"]["p95"] >= leg["tracking"]["solve_time_ms"]["median"]
    index = json.loads((out / "index.json").read_text())
    kinds = {k for e in index["legs"] for k in e["trajectories"]}
    assert kinds == {"planned", "smoothed", "retimed", "flown"}
    for entry in index["legs"]:
        for kind, path in entry["trajectories"].items():
            traj = Trajectory.load(out / path)
            assert traj.kind == kind and len(traj) >= 2
    for name in ("report.md", "summary.md", "summary.csv", "replay.html", "scenario.yaml",
                 "figures/fig5_lqr_rrtstar_vs_smoothed.png", "figures/fig6_lqr_vs_smoothed.png",
                 "figures/fig7_controller_states.png", "figures/fig8_snapshots.png"):
        assert (out / name).is_file() and (out / name).stat().st_size > 0, name
        if name.endswith(".png"):
            assert (out / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    report = (out / "report.md").read_text()
    assert report.count("): clear, min clearance") == len(summary["legs"])
    for fig in ("fig5", "fig6", "fig7", "fig8"):
        assert f"figures/{fig}_" in report
    Scenario.from_yaml(out / "scenario.yaml")                         # the resolved scenario re-loads
    assert astrobee.payload == 0.0


def test_paper_faithful_massless_part_keeps_the_payload_at_zero(tmp_path, astrobee):
    """`part.mass: 0` (the paper keeps the mass properties unchanged): the part is still carried
    (and its clearance checked) but the model's payload never changes."""
    doc = Scenario.load().with_overrides(parts=1).to_dict()
    doc["part"]["mass"] = 0.0
    sc = Scenario.from_dict(doc)
    result = AssemblyMission(sc, tmp_path, robot=astrobee, planner=straight_plan, tracker=perfect_track,
                             progress=False).run()
    assert result.status == "complete"
    assert [leg.tracking["payload"] for leg in result.legs] == [0.0] * 4
    carried = [leg.clearance["part_m"] is not None for leg in result.legs]
    assert carried == [False, False, True, False]


def test_controller_pool_reuses_per_payload_and_rebuilds_without_set_keepouts(monkeypatch, astrobee):
    import ompl_lqr.control as control
    from ompl_lqr.mission.legs import ControllerPool

    built = []

    class Swappable:
        def __init__(self, keepouts):
            self.keepouts, self.swaps = keepouts, 0

        def set_keepouts(self, keepouts):
            self.keepouts, self.swaps = keepouts, self.swaps + 1

    class Plain:
        pass

    def fake_make(name, robot, dt, **options):
        if name == "old" and "max_keepouts" in options:
            raise TypeError("__init__() got an unexpected keyword argument 'max_keepouts'")
        built.append((name, robot.payload, options.get("max_keepouts")))
        return Swappable(options.get("keepouts")) if name == "new" else Plain()

    monkeypatch.setattr(control, "make_controller", fake_make)
    sc = Scenario.load()
    keep = sc.initial_keepouts()
    more = keep.with_part((1.0, 0.0, 0.0), sc.part.matrix(), name="part_0")
    pool = ControllerPool(max_keepouts=11)
    settings = sc.controller.model_copy(update={"name": "new"})
    first, reused = pool.get(astrobee, keep, settings)
    assert not reused and built == [("new", 0.0, 11)]
    again, reused = pool.get(astrobee, more, settings)
    assert reused and again is first and again.swaps == 1 and len(again.keepouts) == 2
    try:
        astrobee.set_payload(1.0)                     # another payload: another model, another controller
        other, reused = pool.get(astrobee, more, settings)
        assert not reused and other is not first
    finally:
        astrobee.set_payload(0.0)
    old = sc.controller.model_copy(update={"name": "old"})
    a, ra = pool.get(astrobee, keep, old)
    b, rb = pool.get(astrobee, keep, old)
    assert a is not b and not ra and not rb and built[-1] == ("old", 0.0, None)   # fallback: rebuilt per leg


def test_guard_off_keeps_the_iteration_caps_without_the_wall_clock_limit(monkeypatch, astrobee):
    import ompl_lqr.control as control
    from ompl_lqr.mission.legs import ControllerPool

    seen = []
    monkeypatch.setattr(control, "make_controller", lambda name, robot, dt, **kw: seen.append(kw) or object())
    sc = Scenario.load()
    for guard in (True, False):
        realtime = sc.controller.realtime.model_copy(update={"guard": guard})
        ControllerPool().get(astrobee, sc.initial_keepouts(), sc.controller.model_copy(update={"realtime": realtime}))
    with_guard, without = seen
    assert with_guard["max_time"] == pytest.approx(0.08) and "max_time" not in without
    assert with_guard["solver_options"] == without["solver_options"] and without["max_iter"] == 3


# ---------------------------------------------------------------------------- faults of the run itself
def _full_disk_after(monkeypatch, n_writes: int):
    """Every atomic write after the first ``n_writes`` fails with ENOSPC once its data is written
    (the temporary file exists, the rename never happens), as on a full disk."""
    import contextlib
    import errno

    import ompl_lqr.atomic as atomic
    import ompl_lqr.control.simulation_log as simulation_log
    import ompl_lqr.mission.resume as resume
    import ompl_lqr.trajectory as trajectory

    real, count = atomic.atomic_path, []

    @contextlib.contextmanager
    def full(path):
        with real(path) as tmp:
            yield tmp
            count.append(path)
            if len(count) > n_writes:
                raise OSError(errno.ENOSPC, "No space left on device", str(path))

    for module in (atomic, simulation_log, resume, trajectory):
        monkeypatch.setattr(module, "atomic_path", full)
    return count


def test_full_disk_mid_mission_fails_the_run_and_leaves_no_temporary_files(tmp_path, astrobee, small_scenario,
                                                                         monkeypatch):
    from ompl_lqr.atomic import TEMP_MARK
    from ompl_lqr.mission import runstate

    writes = _full_disk_after(monkeypatch, 25)
    result = AssemblyMission(small_scenario, tmp_path, robot=astrobee, planner=straight_plan, tracker=perfect_track,
                             progress=False).run(report=True)
    assert len(writes) > 25
    assert result.status == "failed" and "No space left on device" in result.reason and result.report is None
    assert not list(tmp_path.rglob(f".*{TEMP_MARK}*"))          # every failed write cleaned up after itself
    assert not (tmp_path / "report.md").exists()
    on_disk = json.loads((tmp_path / "summary.json").read_text())
    assert on_disk["status"] != "complete"                      # the last summary that could be written ...
    assert runstate.effective_status(on_disk) in ("stopped", "failed")   # ... never reads as running or complete
    assert astrobee.payload == 0.0


def test_full_disk_while_writing_the_report_is_not_complete(tmp_path, astrobee, monkeypatch):
    import errno

    import ompl_lqr.mission.report as report

    def no_space(result, robot, out_dir):
        raise OSError(errno.ENOSPC, "No space left on device", str(out_dir / "figures"))

    monkeypatch.setattr(report, "write_figures", no_space)       # the disk fills up once the legs are flown
    sc = Scenario.load().with_overrides(parts=1)
    result = AssemblyMission(sc, tmp_path, robot=astrobee, planner=straight_plan, tracker=perfect_track,
                             progress=False).run(report=True)
    assert result.status == "failed" and "the report could not be written" in result.reason
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["status"] == "failed" and summary["report"] is None and summary["parts_placed"] == 1


def test_faults_reach_the_tracker_on_the_mission_clock_and_the_payload_can_stay_unknown(tmp_path, astrobee):
    """The scenario's faults: each leg's tracker gets the plan shifted to the leg's start (its
    random stream the leg index) and the perturbed plant; with payload_known false the controllers'
    model never sees the part's mass while the plant carries it."""
    doc = Scenario.load().with_overrides(parts=1).to_dict()
    doc["faults"] = {"seed": 3, "mismatch": {"mass": 0.1, "inertia": 0.1, "payload_known": False},
                     "actuator": {"at": 5.0, "scale": 0.5}}
    sc = Scenario.from_dict(doc)
    seen = []

    def watching(robot, reference, x0, keepouts, settings, *, plant=None, faults=None, **kw):
        seen.append((faults, plant, robot.payload, plant.payload))
        return perfect_track(robot, reference, x0, keepouts, settings, **kw)

    mission = AssemblyMission(sc, tmp_path, robot=astrobee, planner=straight_plan, tracker=watching, progress=False)
    result = mission.run()
    assert result.status == "complete" and mission.plant is not astrobee
    assert mission.plant.total_mass() == pytest.approx(1.1 * astrobee.total_mass())
    for leg, (faults, plant, model_payload, true_payload) in zip(result.legs, seen):
        assert faults.offset == pytest.approx(leg.t0) and faults.stream == leg.index and faults.seed == 3
        assert plant is mission.plant and model_payload == 0.0
        assert true_payload == (sc.part.mass if leg.kind == "to_place" else 0.0)
        assert leg.payload_kg == true_payload
    assert mission.plant.payload == 0.0 and astrobee.payload == 0.0


@pytest.mark.slow
def test_same_seed_gives_bit_identical_missions_in_separate_processes(tmp_path):
    """`ompl-lqr assemble --parts 2` with the same seed, each in its own process: twice straight, and
    once SIGKILLed as leg 4 starts and then resumed (`--resume`). With the default budgets (planner
    iterations, a fixed computation delay, iteration-capped solvers) the trajectory files and the
    summaries (timing fields aside) of all three are identical. A run whose wall-clock guard bound
    (an overloaded machine) must say so, and then nothing may differ before the first leg either run
    flagged."""
    import os
    import signal
    import subprocess
    import sys
    import time

    root = Path(__file__).resolve().parent.parent
    env = {**os.environ, "PYTHONPATH": str(root)}

    def command(out, *extra):
        return [sys.executable, "-m", "ompl_lqr.cli", "-q", "--seed", "7", "assemble", "--parts", "2", "--out",
                str(out), "--no-progress", *extra]

    a, b, c = tmp_path / "a", tmp_path / "b", tmp_path / "c"
    for out in (a, b):
        proc = subprocess.run(command(out), cwd=root, capture_output=True, text=True, env=env, timeout=900)
        assert proc.returncode == 0, proc.stderr[-2000:]
    killed = subprocess.Popen(command(c), cwd=root, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.time() + 600
    while not (c / "legs" / "04_to_printer_part1" / "scene.yaml").exists():
        assert killed.poll() is None and time.time() < deadline, "the mission ended before it could be killed"
        time.sleep(0.1)
    os.kill(killed.pid, signal.SIGKILL)
    killed.wait(30)
    proc = subprocess.run(command(c, "--resume"), cwd=root, capture_output=True, text=True, env=env, timeout=900)
    assert proc.returncode == 0, proc.stderr[-2000:]
    resumed = json.loads((c / "summary.json").read_text())
    assert resumed["resumed_legs"] == 4 and resumed["status"] == "complete"
    _same_flights(a, b)
    _same_flights(a, c)


def _same_flights(dir_a: Path, dir_b: Path) -> None:
    """Two mission folders fly the same legs bit for bit (up to the first leg either flagged as
    timing-dependent, all of them when neither did)."""
    a, b = (json.loads((d / "summary.json").read_text()) for d in (dir_a, dir_b))
    assert a["reproducible"]["planning"] and b["reproducible"]["planning"]
    flagged = [i for i, (la, lb) in enumerate(zip(a["legs"], b["legs"]))
               if not (la["tracking"]["realtime"]["reproducible"] and lb["tracking"]["realtime"]["reproducible"])]
    first_flagged = flagged[0] if flagged else len(a["legs"])
    assert (first_flagged == len(a["legs"])) == (a["reproducible"]["all"] and b["reproducible"]["all"])
    for la, lb in zip(a["legs"][:first_flagged], b["legs"][:first_flagged]):
        assert la["files"] == lb["files"]
        traj = {k: v for k, v in la["files"].items() if k in ("planned", "smoothed", "retimed", "flown")}
        assert set(traj) >= {"flown", "retimed"}
        for kind, rel in traj.items():            # bit for bit (zip time stamps aside: compare the arrays)
            ta, tb = Trajectory.load(dir_a / rel), Trajectory.load(dir_b / rel)
            for name in ("t", "x", "u"):
                assert getattr(ta, name).tobytes() == getattr(tb, name).tobytes(), (la["name"], kind, name)
            assert ta.meta == tb.meta
        if "scene" in la["files"]:
            assert (dir_a / la["files"]["scene"]).read_text() == (dir_b / lb["files"]["scene"]).read_text()
        assert _untimed(la) == _untimed(lb)
    if first_flagged == len(a["legs"]):
        assert _untimed({k: v for k, v in a.items() if k != "resumed_legs"}) == \
            _untimed({k: v for k, v in b.items() if k != "resumed_legs"})


TIMING_KEYS = {"wall_time_s", "planning_time_s", "postprocess_s", "build_time_s", "solve_time_ms", "timings_ms",
               "compute_ms", "run", "realtime", "reused"}


def _untimed(doc):
    """A summary or leg dict without its timing fields (wall clock, solve and computation times,
    the deadline-miss counts: measurements, which under the fixed delay change no trajectory)."""
    if isinstance(doc, dict):
        return {k: _untimed(v) for k, v in doc.items() if k not in TIMING_KEYS and k != "deadline_miss"}
    if isinstance(doc, list):
        return [_untimed(v) for v in doc]
    return doc
