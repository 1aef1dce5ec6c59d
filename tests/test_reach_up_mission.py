"""The shipped so3 assembly (data/scenes/reach_up_assembly.yaml, issue 12): a 2-part mission whose
first placement needs the arm straight up (base pitch = pi/2, the Euler form's singularity), flown
end to end by ``ompl-lqr assemble``; a resume across the pitched legs; the PANOC NMPC flying every
leg's chart with one compiled problem."""
from __future__ import annotations

import json

import numpy as np
import pytest

from ompl_lqr.commands import assemble as assemble_command
from ompl_lqr.errors import SceneError
from ompl_lqr.mission import legs as adapters
from ompl_lqr.mission.assembly import AssemblyMission
from ompl_lqr.mission.scenario import Scenario
from ompl_lqr.model import RobotModel, so3
from ompl_lqr.trajectory import Trajectory

NAME = "reach_up_assembly"


def _pitches(flown: Trajectory) -> np.ndarray:
    """ZYX pitch of every flown state [rad], from the rotation (the leg's chart in its meta)."""
    C = np.asarray(flown.meta["chart_centre"])
    return np.array([np.arcsin(-np.clip((C @ so3.exp3(x[3:6]))[2, 0], -1, 1)) for x in flown.x])


@pytest.fixture(scope="module")
def flown(tmp_path_factory):
    """``ompl-lqr assemble --scenario reach_up_assembly --controller ltv-mpc`` (the LTV-MPC: no
    code generation), both parts."""
    from _assemble_cli import parse_assemble

    out = tmp_path_factory.mktemp("reach_up") / "assemble"
    args = parse_assemble(["--scenario", NAME, "--controller", "ltv-mpc", "--out", str(out), "--no-progress", "-q"])
    rc = assemble_command.run(args)
    summary = json.loads((out / "summary.json").read_text())
    assert rc == 0, summary["reason"]
    return out, summary


@pytest.mark.slow
def test_the_mission_places_both_parts_with_the_arm_straight_up_for_the_first(flown):
    out, summary = flown
    assert summary["status"] == "complete" and summary["parts_placed"] == 2
    sc = Scenario.load(NAME)
    robot = RobotModel.load("astrobee_arm", attitude="so3")
    charts = set()
    for leg in summary["legs"]:
        assert leg["status"] == "ok"
        assert leg["clearance"]["clear"] and leg["clearance"]["min_clearance_m"] > 0
        traj = Trajectory.load(out / leg["files"]["flown"])
        assert traj.meta["attitude_form"] == "so3"
        charts.add(tuple(np.round(traj.meta["chart_centre"], 6).ravel()))
        if leg["kind"] == "to_place":
            assert leg["placement_error_m"] <= sc.checks.placement_tolerance
            robot.set_chart_centre(np.asarray(traj.meta["chart_centre"]))
            ee = robot.end_effector_position(traj.x[-1])
            assert np.linalg.norm(ee - sc.targets()[leg["part"]]) == pytest.approx(leg["placement_error_m"], abs=1e-9)
    assert len(charts) >= 3                     # re-centred per leg (level, half-way up, up)
    place_up = Trajectory.load(out / summary["legs"][2]["files"]["flown"])
    pitch = _pitches(place_up)
    assert pitch[0] == pytest.approx(0.0, abs=0.02)
    assert pitch[-1] == pytest.approx(np.pi / 2, abs=0.01)    # the arm straight up: ZYX angles are singular here
    release = Trajectory.load(out / summary["legs"][3]["files"]["flown"])
    assert np.all(np.abs(_pitches(release) - np.pi / 2) < 0.02)   # backed off straight down, still pointing up
    back = Trajectory.load(out / summary["legs"][4]["files"]["flown"])
    assert _pitches(back)[-1] == pytest.approx(0.0, abs=0.01)     # level again at the printer
    place_level = Trajectory.load(out / summary["legs"][6]["files"]["flown"])
    assert np.abs(_pitches(place_level)).max() < 0.05
    with pytest.raises(SceneError, match="attitude_form: so3"):   # the Euler form cannot fly it
        Scenario.from_dict({**sc.to_dict(), "attitude_form": "euler"})


@pytest.mark.slow
def test_a_resume_after_the_pitched_legs_flies_the_same_mission(tmp_path, flown):
    """Interrupted while leg 4 flies (from the arm-up retreat back to the printer), resumed: legs
    0-3 kept, the robot continues from leg 3's end in the chart it recorded, and legs 4-7 fly
    as in the straight run."""
    out_straight, straight = flown
    sc = Scenario.load(NAME).with_overrides(controller="ltv-mpc")
    calls = []

    def interrupting(*args, **kw):
        calls.append(1)
        if len(calls) == 5:
            raise KeyboardInterrupt
        return adapters.track_leg(*args, **kw)

    out = tmp_path / "run"
    mission = AssemblyMission(sc, out, progress=False)
    mission.track = interrupting
    with pytest.raises(KeyboardInterrupt):
        mission.run()
    again = AssemblyMission(sc, out, progress=False)
    resumed = again.run(resume=True, report=True)
    assert resumed.status == "complete" and resumed.resumed_legs == 4
    # the timeline (report, Fig. 8, replay) is in the mission chart, the robot back in it: the
    # end-effector drawn at each release is on its part, kept legs and flown ones alike
    np.testing.assert_array_equal(again.robot.chart_centre, np.eye(3))
    for leg in (resumed.legs[2], resumed.legs[6]):
        x = resumed.timeline.state_at(leg.t0 + leg.duration)
        ee = again.robot.end_effector_position(x)
        assert np.linalg.norm(ee - sc.targets()[leg.part]) == pytest.approx(leg.placement_error_m, abs=1e-9)
    for leg in straight["legs"][4:]:
        a = Trajectory.load(out / leg["files"]["flown"])
        b = Trajectory.load(out_straight / leg["files"]["flown"])
        np.testing.assert_allclose(a.x, b.x, atol=1e-9)
        np.testing.assert_allclose(a.meta["chart_centre"], b.meta["chart_centre"], atol=1e-12)


@pytest.mark.slow
@pytest.mark.compiler
def test_one_compiled_nmpc_flies_every_legs_chart(tmp_path):
    """The scenario's PANOC NMPC takes the so3 chart centre as a parameter of its compiled problem:
    one controller serves all four legs of part 0 (three charts), the part is placed from below."""
    sc = Scenario.load(NAME).with_overrides(parts=1, controller="nmpc")
    result = AssemblyMission(sc, tmp_path, progress=False).run()
    assert result.status == "complete", [leg.reason for leg in result.legs]
    assert [leg.tracking["reused"] for leg in result.legs] == [False, True, True, True]
    assert result.legs[2].placement_error_m <= sc.checks.placement_tolerance
    assert all(leg.clearance["clear"] for leg in result.legs)
    place = Trajectory.load(tmp_path / result.legs[2].files["flown"])
    assert _pitches(place)[-1] == pytest.approx(np.pi / 2, abs=0.01)
    assert not any(leg.tracking["status_counts"].get("lqr", 0) for leg in result.legs)   # no fallback steps
