"""``assemble --resume``: a stopped mission continues after its last finished leg with the robot
state, payload and keep-outs restored, and ends where a straight run ends."""
from __future__ import annotations

import json

import numpy as np
import pytest

from ompl_lqr.errors import InputError
from ompl_lqr.mission.assembly import AssemblyMission
from ompl_lqr.mission.scenario import Scenario
from test_assembly import perfect_track, straight_plan
from test_runstate import killed_run

TIMING = {"wall_time_s", "build_time_s"}


@pytest.fixture(scope="module")
def scenario():
    return Scenario.load().with_overrides(parts=2)


@pytest.fixture(scope="module")
def straight(tmp_path_factory, astrobee, scenario):
    out = tmp_path_factory.mktemp("straight")
    result = AssemblyMission(scenario, out, robot=astrobee, planner=straight_plan, tracker=perfect_track,
                             progress=False).run()
    assert result.status == "complete"
    return result


def _interrupting(at_call: int):
    calls = []

    def track(robot, reference, x0, keepouts, settings, **kw):
        calls.append(1)
        if len(calls) == at_call:
            raise KeyboardInterrupt
        return perfect_track(robot, reference, x0, keepouts, settings, **kw)
    return track


def _legs_without_timing(result):
    return [{k: v for k, v in leg.as_dict().items() if k not in TIMING} for leg in result.legs]


def _same_mission(resumed, straight):
    """Placed parts, their events, every leg's keep-outs, payload, clock and errors: identical."""
    assert resumed.status == "complete" and resumed.parts_placed == straight.parts_placed
    for a, b in zip(resumed.timeline.parts, straight.timeline.parts):
        np.testing.assert_array_equal(a.placed_at, b.placed_at)
        assert (a.printed_at, a.grasped_at, a.released_at) == (b.printed_at, b.grasped_at, b.released_at)
    assert _legs_without_timing(resumed) == _legs_without_timing(straight)
    for leg in straight.legs:
        np.testing.assert_array_equal(resumed.trajectories[leg.name]["flown"].x, straight.trajectories[leg.name]["flown"].x)


def test_interrupted_mission_resumes_with_parts_payload_and_keepouts_restored(tmp_path, astrobee, scenario, straight):
    """Ctrl-C while leg 6 (part 1 to its place, carrying it) flies: legs 0-5 are kept; the resumed
    leg 6 flies from the grasp's end state, with the part's mass and part 0 as a keep-out."""
    out = tmp_path / "run"
    with pytest.raises(KeyboardInterrupt):
        AssemblyMission(scenario, out, robot=astrobee, planner=straight_plan, tracker=_interrupting(7),
                        progress=False).run()
    stopped = json.loads((out / "summary.json").read_text())
    assert stopped["status"] == "interrupted" and stopped["legs"][6]["status"] == "failed"
    assert astrobee.payload == 0.0
    seen = []

    def watching(robot, reference, x0, keepouts, settings, **kw):
        seen.append((robot.payload, list(keepouts.names), np.array(x0)))
        return perfect_track(robot, reference, x0, keepouts, settings, **kw)

    resumed = AssemblyMission(scenario, out, robot=astrobee, planner=straight_plan, tracker=watching,
                              progress=False).run(resume=True, report=True)
    assert resumed.resumed_legs == 6 and len(seen) == 2          # legs 6 and 7 flown again, no more
    payload, names, x0 = seen[0]
    assert payload == scenario.part.mass and "part_0" in names
    np.testing.assert_array_equal(x0, straight.trajectories["05_grasp_part1"]["flown"].x[-1])
    _same_mission(resumed, straight)
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "complete" and summary["resumed_legs"] == 6 and summary["report"] == "report.md"
    assert len(summary["legs"]) == 8 and (out / "report.md").read_text().count("): clear") == 8
    assert astrobee.payload == 0.0


@pytest.mark.slow
def test_sigkilled_mission_resumes_to_the_straight_runs_parts(tmp_path, astrobee, scenario, straight):
    out = killed_run(tmp_path)                                  # killed while leg 3 flew
    resumed = AssemblyMission(scenario, out, robot=astrobee, planner=straight_plan, tracker=perfect_track,
                              progress=False).run(resume=True)
    assert resumed.resumed_legs == 3
    _same_mission(resumed, straight)


def test_resume_refuses_another_scenario_or_seed(tmp_path, astrobee, scenario):
    out = tmp_path / "run"
    with pytest.raises(KeyboardInterrupt):
        AssemblyMission(scenario, out, robot=astrobee, planner=straight_plan, tracker=_interrupting(3),
                        progress=False).run()
    other = Scenario.load().with_overrides(parts=3)
    with pytest.raises(InputError, match="another scenario"):
        AssemblyMission(other, out, robot=astrobee, planner=straight_plan, tracker=perfect_track,
                        progress=False).run(resume=True)
    with pytest.raises(InputError, match="--seed 1"):
        AssemblyMission(scenario, out, robot=astrobee, seed=2, planner=straight_plan, tracker=perfect_track,
                        progress=False).run(resume=True)
    # nothing to resume in an empty folder: a fresh start
    fresh = AssemblyMission(scenario, tmp_path / "empty", robot=astrobee, planner=straight_plan,
                            tracker=perfect_track, progress=False).run(resume=True)
    assert fresh.status == "complete" and fresh.resumed_legs == 0


def test_a_run_stored_before_a_new_scenario_field_still_resumes(tmp_path, astrobee, scenario, straight):
    """A scenario.yaml written before a field existed (here ``attitude_form``, added with its
    default since) is read through today's schema: the same mission, so it resumes; a changed
    value is still another scenario."""
    import yaml

    out = tmp_path / "run"
    with pytest.raises(KeyboardInterrupt):
        AssemblyMission(scenario, out, robot=astrobee, planner=straight_plan, tracker=_interrupting(3),
                        progress=False).run()
    stored = yaml.safe_load((out / "scenario.yaml").read_text())
    assert stored.pop("attitude_form") == "euler"
    (out / "scenario.yaml").write_text(yaml.safe_dump(stored, sort_keys=False))
    resumed = AssemblyMission(scenario, out, robot=astrobee, planner=straight_plan, tracker=perfect_track,
                              progress=False).run(resume=True)
    assert resumed.resumed_legs == 2
    _same_mission(resumed, straight)


# ---------------------------------------------------------------------------- with scenario events
def perfect_pieces(robot, reference, x0, keepouts, settings, *, joint_targets=None, until=None, **_):
    """Flies the reference exactly up to ``until`` on the control grid, with a log (a leg flown in
    pieces at events joins them)."""
    from ompl_lqr.control.simulation_log import SimulationLog
    from ompl_lqr.mission.legs import TrackedLeg

    t0, dt = float(reference.t[0]), settings.dt
    until = reference.t[-1] + settings.settle_time if until is None else until
    n = int(np.ceil((until - t0) / dt - 1e-9))
    t = t0 + dt * np.arange(n + 1)
    x = np.array([reference.state_at(tk) for tk in t])
    if joint_targets is not None:
        x[:, robot.layout.joints] = joint_targets
    zeros = np.zeros((n, robot.nu))
    log = SimulationLog("perfect", t, x, zeros, zeros, x, np.zeros(n), np.zeros(n, int), ["ok"] * n, [[] for _ in range(n)],
                        [""] * n, {}, np.full(n + 1, np.inf))
    return TrackedLeg(log.to_trajectory(), {}, log)


def test_a_resumed_mission_reapplies_the_scenario_events(tmp_path, astrobee):
    doc = Scenario.load().with_overrides(parts=2).to_dict()
    doc["events"] = [   # far from every route: applied (leg 1 in flight, leg 3 in flight), nothing to replan
        {"at": 0.5, "leg": 1, "kind": "appear", "keepout": {"name": "debris", "center": [2.5, -1.2, 1.2],
                                                            "semi_axes": [0.05, 0.05, 0.05]}},
        {"at": 0.3, "leg": 3, "kind": "drift", "keepout": {"name": "debris", "velocity": [0.0, 0.02, 0.0], "duration": 5.0}}]
    sc = Scenario.from_dict(doc, "test")
    straight = AssemblyMission(sc, tmp_path / "straight", robot=astrobee, planner=straight_plan,
                               tracker=perfect_pieces, progress=False).run()
    assert straight.status == "complete" and [e["event"] for e in straight.events] == [0, 1]
    assert [r["reference_free"] for r in straight.replans()] == [None, None]     # manipulation legs

    def interrupting(robot, reference, x0, keepouts, settings, **kw):
        if robot.payload > 0 and "part_0" in keepouts.names:      # leg 6: part 1 carried, part 0 placed
            raise KeyboardInterrupt
        return perfect_pieces(robot, reference, x0, keepouts, settings, **kw)

    out = tmp_path / "run"
    with pytest.raises(KeyboardInterrupt):
        AssemblyMission(sc, out, robot=astrobee, planner=straight_plan, tracker=interrupting, progress=False).run()
    seen = []

    def watching(robot, reference, x0, keepouts, settings, **kw):
        seen.append(keepouts)
        return perfect_pieces(robot, reference, x0, keepouts, settings, **kw)

    resumed = AssemblyMission(sc, out, robot=astrobee, planner=straight_plan, tracker=watching,
                              progress=False).run(resume=True)
    assert resumed.resumed_legs == 6
    assert resumed.events == straight.events
    i = seen[0].physical.names.index("debris")               # restored where the drift left it (0.1 m along +y)
    np.testing.assert_allclose(seen[0].physical.centers[i], [2.5, -1.1, 1.2], atol=1e-9)
    _same_mission(resumed, straight)
