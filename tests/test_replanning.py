"""In-flight replanning (ompl_lqr/mission/replanning.py): the reference helpers against plain loops,
the free-reference check against dense brute force, and the split flight against the unsplit one
(a feed-forward controller on the real model, stand-in planner and mission)."""
from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from ompl_lqr.control.base import Controller, StepInfo
from ompl_lqr.control.reference import rest_to_rest_reference
from ompl_lqr.control.simulator import simulate
from ompl_lqr.errors import PlanningError
from ompl_lqr.mission.events import EventSchedule, EventSpec, apply_event
from ompl_lqr.mission.legs import PlannedLeg, TrackedLeg
from ompl_lqr.mission.acceptance import flown_clearance
from ompl_lqr.mission.replanning import LegFlight, cut, join_logs, reference_free, splice
from ompl_lqr.mission.scenario import Scenario
from ompl_lqr.scene import EllipsoidSet, KeepOuts
from ompl_lqr.trajectory import Trajectory


class FeedForward(Controller):
    """Open loop: the reference's input at t (stateless, so a split flight must equal the whole)."""

    name, dt = "feedforward", 0.1

    def reset(self, reference, x0):
        self.reference = reference

    def step(self, t, x):
        return self.reference.input_at(t), StepInfo()


def line(robot, start, goal, duration=10.0, t0=0.0) -> Trajectory:
    lay = robot.layout
    a, b = np.zeros(robot.nx), np.zeros(robot.nx)
    a[lay.position], b[lay.position] = start, goal
    ref = rest_to_rest_reference(robot, a, b, duration, dt=0.0333)   # samples off the control grid
    return Trajectory(ref.t + t0, ref.x, ref.u, {"kind": "retimed"})


def toy(n=7, m=2, t0=0.0, seed=0):
    rng = np.random.default_rng(seed)
    return Trajectory(t0 + np.cumsum(rng.uniform(0.1, 0.5, n)), rng.normal(size=(n, 3)), rng.normal(size=(n, m)))


# ---------------------------------------------------------------------------- references
def test_cut_and_splice_against_plain_loops():
    old, new = toy(9), toy(6, t0=1.3, seed=1)
    t = float(0.5 * (old.t[3] + old.t[4]))
    c = cut(old, t)
    assert c.t[0] == t and np.all(np.diff(c.t) > 0)
    np.testing.assert_allclose(c.x[0], [np.interp(t, old.t, old.x[:, i]) for i in range(3)], atol=1e-12)
    np.testing.assert_array_equal(c.u[0], old.u[3])                # the input held at t
    np.testing.assert_array_equal(c.x[1:], old.x[4:])
    past = cut(old, old.t[-1] + 2.0)                                # past the end: the last state held
    np.testing.assert_array_equal(past.x, [old.x[-1], old.x[-1]])
    new = Trajectory(new.t - new.t[0] + t, new.x, new.u)
    s = splice(old, new, t)
    rows = [(ti, xi) for ti, xi in zip(old.t, old.x) if ti < t] + list(zip(new.t, new.x))
    np.testing.assert_array_equal(s.t, [r[0] for r in rows])
    np.testing.assert_array_equal(s.x, [r[1] for r in rows])
    assert s.meta["spliced_at"] == [t]


def test_reference_free_against_dense_time_brute_force(astrobee):
    ref = line(astrobee, (0.0, 0.0, 0.0), (2.0, 0.0, 0.0))
    base = KeepOuts.build(EllipsoidSet.empty())
    outcomes = set()
    for x, vy, duration in ((1.0, 0.5, 2.0), (1.0, 0.2, 3.0), (1.0, 0.2, 10.0), (1.0, -0.1, 5.0),
                            (2.0, 0.1, 10.0)):       # the last one reaches the goal after the reference ends
        crossing = {"at": 0.0, "kind": "appear", "keepout": {"name": "d", "center": [x, -1.0, 0.0], "semi_axes": [0.1] * 3}}
        keep = apply_event(base, EventSpec.model_validate(crossing), 0.0)
        drift = {"at": 1.0, "kind": "drift", "keepout": {"name": "d", "velocity": [0.0, vy, 0.0], "duration": duration}}
        keep = apply_event(keep, EventSpec.model_validate(drift), 1.0)
        for t in (0.0, 3.0, 6.0):
            dense = np.linspace(t, ref.t[-1] + 30.0, 40000)      # the path at its times, then the hold
            pts = np.column_stack([np.interp(dense, ref.t, ref.x[:, i]) for i in range(3)])
            brute = bool(np.all(keep.is_free(pts, dense)))
            assert reference_free(ref, t, keep) == brute, (x, vy, duration, t)
            outcomes.add((brute, t if x == 2.0 else None))
    assert {(True, None), (False, None), (False, 6.0)} <= outcomes     # free, blocked, blocked by the hold alone


# ---------------------------------------------------------------------------- the split flight
class Stand:
    """A stand-in mission for LegFlight: the real model, a feed-forward tracker, a planner that
    records its calls and flies a line from the scene's start to the goal (or fails ``fail`` times)."""

    def __init__(self, robot, events, fail=0):
        doc = Scenario.load().with_overrides(parts=1).to_dict()
        doc["events"] = events
        doc["replanning"] = {"budget": 1.0, "iterations": 50, "retries": 1, "hover_time": 2.0}
        self.scenario = Scenario.from_dict(doc, "test")
        self.robot = self.plant = robot
        self.seed, self.fail, self.calls, self.tracked = 1, fail, [], []
        self.events = EventSchedule(self.scenario.events, self.scenario.controller.dt)

    def track(self, robot, reference, x0, keepouts, settings, *, plant=None, until=None, **_):
        self.tracked.append((float(reference.t[0]), float(until), list(keepouts.names)))   # what the controller knew
        log = simulate(plant, FeedForward(), reference, x0, duration=until - reference.t[0])
        return TrackedLeg(log.to_trajectory(), {}, log)

    def plan(self, robot, scene, settings, *, seed, start_time):
        self.calls.append(SimpleNamespace(start=scene.start, settings=settings, seed=seed, start_time=start_time))
        if len(self.calls) <= self.fail:
            raise PlanningError("stand-in planner: no solution")
        ref = line(robot, scene.start[:3], scene.goal[:3], 8.0, t0=start_time)
        return PlannedLeg(ref, ref, ref, {"planning_time_s": 0.01, "iterations": settings.iterations_per_leg})

    def _leg_scene(self, leg, x, goal, keep, held=(), file=None):
        return SimpleNamespace(keepouts=keep, start=np.array(x), goal=np.array(goal))


def fly(stand, robot, ref):
    keep = KeepOuts.build(EllipsoidSet.empty(), inflation=stand.scenario.inflation())
    flight = LegFlight(stand, SimpleNamespace(index=0), t0=0.0, goal=ref.x[-1], joints=None,
                       held=lambda x, k: [], faults=None, planned=True)
    return flight.fly(ref, ref.x[0].copy(), keep)


def debris(center, at=2.0):
    return [{"at": at, "kind": "appear", "keepout": {"name": "debris", "center": center, "semi_axes": [0.05] * 3}}]


def test_a_flight_split_at_an_event_that_blocks_nothing_is_the_unsplit_flight(astrobee):
    ref = line(astrobee, (0.0, 0.0, 0.0), (1.0, 0.0, 0.0))
    stand = Stand(astrobee, debris([0.5, 1.2, 0.0]))
    flight = fly(stand, astrobee, ref)
    whole = simulate(astrobee, FeedForward(), ref, ref.x[0], duration=ref.duration + stand.scenario.controller.settle_time)
    assert flight.replans[0]["reference_free"] is True and not flight.replans[0]["replanned"]
    assert flight.reference is None and not stand.calls and len(flight.pieces) == 2
    np.testing.assert_allclose(flight.tracked.flown.t, whole.t, atol=1e-12)
    np.testing.assert_allclose(flight.tracked.flown.x, whole.x, atol=1e-9)
    np.testing.assert_allclose(flight.tracked.log.u, whole.u, atol=1e-12)
    assert flight.tracked.log.summary()["steps"] == whole.summary()["steps"]
    assert flight.pieces[0][1].names == () and flight.pieces[1][1].names == ("debris",)


def test_a_blocking_event_replans_from_the_state_predicted_at_the_end_of_the_budget_and_splices(astrobee):
    ref = line(astrobee, (0.0, 0.0, 0.0), (1.0, 0.0, 0.0))
    stand = Stand(astrobee, debris([0.6, 0.0, 0.0]))
    flight = fly(stand, astrobee, ref)
    record = flight.replans[0]
    assert record["reference_free"] is False and record["replanned"] and record["success"]
    (call,) = stand.calls
    assert call.start_time == pytest.approx(3.0) and call.settings.iterations_per_leg == 50
    assert call.settings.retries == 0
    flown = flight.tracked.flown
    k = int(np.argmin(abs(flown.t - 3.0)))           # plant == model, no faults: the prediction is exact
    np.testing.assert_allclose(call.start, flown.x[k], atol=1e-9)
    s = flight.reference
    np.testing.assert_array_equal(s.x[s.t < 3.0 - 1e-9], ref.x[ref.t < 3.0 - 1e-9])
    np.testing.assert_allclose(s.t[s.t >= 3.0 - 1e-9], flight.new_references[0].t)
    assert record["splice_time_s"] == pytest.approx(3.0) and len(flight.pieces) == 3
    end = s.t[-1] + stand.scenario.controller.settle_time       # flown on to the control grid
    assert end - 1e-9 <= flown.t[-1] < end + stand.scenario.controller.dt


def test_failed_attempts_use_their_budget_then_the_robot_stops_and_plans_from_rest(astrobee):
    ref = line(astrobee, (0.0, 0.0, 0.0), (1.0, 0.0, 0.0))
    stand = Stand(astrobee, debris([0.8, 0.0, 0.0], at=1.0), fail=2)
    flight = fly(stand, astrobee, ref)
    record = flight.replans[0]
    attempts = record["attempts"]
    assert [a["mode"] for a in attempts] == ["in_flight", "in_flight", "hover"]
    assert [a["success"] for a in attempts] == [False, False, True]
    assert [a["start_time_s"] for a in attempts] == pytest.approx([1.0, 2.0, 4.0])     # budgets 1 s, 2 s
    assert [a["iterations"] for a in attempts] == [50, 100, None]
    assert [c.start_time for c in stand.calls] == pytest.approx([2.0, 4.0, 6.0])
    assert stand.calls[-1].settings == stand.scenario.planner        # the leg's own budget from rest
    assert record["fallback"] == "hover" and record["splice_time_s"] == pytest.approx(6.0)


def test_when_every_attempt_fails_the_leg_fails_with_the_attempts_recorded(astrobee):
    ref = line(astrobee, (0.0, 0.0, 0.0), (1.0, 0.0, 0.0))
    stand = Stand(astrobee, debris([0.8, 0.0, 0.0], at=1.0), fail=3)
    keep = KeepOuts.build(EllipsoidSet.empty(), inflation=stand.scenario.inflation())
    flight = LegFlight(stand, SimpleNamespace(index=0), t0=0.0, goal=ref.x[-1], joints=None,
                       held=lambda x, k: [], faults=None, planned=True)
    with pytest.raises(PlanningError, match="replanning after event 0"):
        flight.fly(ref, ref.x[0].copy(), keep)
    (record,) = flight.replans
    assert record["success"] is False and not record["replanned"] and len(record["attempts"]) == 3


def test_join_logs_of_one_piece_is_that_piece_and_pieces_concatenate(astrobee):
    ref = line(astrobee, (0.0, 0.0, 0.0), (0.5, 0.0, 0.0), 3.0)
    a = simulate(astrobee, FeedForward(), cut(ref, 0.0), ref.x[0], duration=1.0)
    b = simulate(astrobee, FeedForward(), cut(ref, 1.0), a.x[-1], duration=2.0)
    assert join_logs([a]) is a
    j = join_logs([a, b])
    assert j.steps == a.steps + b.steps and len(j.t) == j.steps + 1 and len(j.status) == j.steps
    np.testing.assert_array_equal(j.x, np.vstack([a.x, b.x[1:]]))


# ---------------------------------------------------------------------------- the real thing
@pytest.mark.slow
def test_two_part_mission_with_an_appear_and_a_drift_replans_in_flight_and_stays_clear(tmp_path, astrobee):
    """`ompl-lqr assemble --scenario pyramid_replan --parts 2`: each event blocks the reference it
    meets (checked, not assumed), the robot replans in flight and splices, and every leg is clear."""
    import json

    from _assemble_cli import parse_assemble
    from ompl_lqr.commands import assemble as assemble_command
    from ompl_lqr.viz.replay import extract_payload

    out = tmp_path / "assemble"
    args = parse_assemble(["--scenario", "pyramid_replan", "--parts", "2", "--out", str(out), "--no-progress", "-q"])
    rc = assemble_command.run(args)
    summary = json.loads((out / "summary.json").read_text())
    assert rc == 0 and summary["status"] == "complete" and summary["parts_placed"] == 2, summary["reason"]
    for leg in summary["legs"]:
        assert leg["status"] == "ok" and leg["clearance"]["clear"] and leg["clearance"]["min_clearance_m"] > 0, leg
    replans = summary["replans"]
    assert [(r["kind"], r["leg"]) for r in replans] == [("appear", "02_to_place_part0"), ("drift", "06_to_place_part1")]
    for r in replans:
        assert r["reference_free"] is False, r                        # the event did block the reference
        assert r["replanned"] and r["success"] and r["fallback"] is None
        first = r["attempts"][0]
        assert first["success"] and first["planner_iterations"] == first["iterations"] == 300
        assert r["splice_time_s"] == pytest.approx(r["time_s"] + first["budget_s"])
        leg = next(d for d in summary["legs"] if d["name"] == r["leg"])
        spliced, initial = (Trajectory.load(out / leg["files"][k]) for k in ("retimed", "retimed_initial"))
        flown = Trajectory.load(out / leg["files"]["flown"])
        cut_at = r["splice_time_s"] - leg["t0"]
        before = initial.t < cut_at - 1e-9
        np.testing.assert_array_equal(spliced.x[: before.sum()], initial.x[before])     # the old reference until the splice
        assert np.max(np.abs(spliced.x[before.sum():, :3] - np.array([initial.state_at(t)[:3] for t in
                                                                         spliced.t[before.sum():]]))) > 0.05
        assert np.all(np.diff(flown.t) > 0) and flown.t[-1] >= spliced.t[-1]            # one flight, no stop
        speed = np.linalg.norm(flown.x[:, astrobee.layout.linear_velocity], axis=1)
        at = np.searchsorted(flown.t, cut_at)
        assert speed[at] > 0.02                                        # still moving when the new reference starts
    report = (out / "report.md").read_text()
    assert "## Events and replanning" in report and report.count("the rest of the reference was blocked") == 2
    payload = extract_payload((out / "replay.html").read_text())
    assert len(payload["replans"]) == 2 and all(m["xyz"] for m in payload["replans"])
    assert [k["name"] for k in payload["keepouts"]] == ["debris"]


def test_an_event_in_the_way_of_the_arm_alone_blocks_the_reference(astrobee):
    """Flying along +y with the arm retracted (the end-effector 0.315 m out along -x), debris
    appears on the end-effector's way but 0.315 m from the base's: the base ball clears it (its
    inflated keep-out is 0.286 m), the arm would not, so the rest of the reference is blocked and
    the robot replans."""
    ref = line(astrobee, (0.0, 0.0, 0.0), (0.0, 1.0, 0.0))
    ee = astrobee.end_effector_position(ref.x[0]) - ref.x[0, :3]
    assert ee == pytest.approx([-0.315, 0.0, 0.0], abs=1e-6)
    debris_at = [ee[0], 0.7, 0.0]
    stand = Stand(astrobee, [{"at": 2.0, "kind": "appear",
                              "keepout": {"name": "debris", "center": debris_at, "semi_axes": [0.03] * 3}}])
    keep = KeepOuts.build(EllipsoidSet.empty(), inflation=stand.scenario.inflation()).with_part(
        debris_at, np.eye(3) / 0.03**2, name="debris")
    assert reference_free(ref, 2.0, keep)                       # the base ball alone would fly on
    flight = fly(stand, astrobee, ref)
    record = flight.replans[0]
    assert record["reference_free"] is False and record["replanned"] and len(stand.calls) == 1


def test_an_event_inside_a_failed_attempts_budget_counts_in_the_clearance_check_from_its_time(astrobee):
    """Debris blocks the route at t = 2 s; the first attempt fails, so the robot flies the old
    reference until 3 s. A second keep-out appears at 2.5 s on that stretch (where the base is at
    2.8 s): the controller is given it at 2.5 s (the flight is split there), and the leg's clearance
    check sees it from 2.5 s on (a piece from 2.5 s with it, which the flight touches), not before."""
    ref = line(astrobee, (0.0, 0.0, 0.0), (1.0, 0.0, 0.0))
    at_28 = ref.state_at(2.8)[:3].tolist()
    events = debris([0.6, 0.0, 0.0]) + [{"at": 2.5, "kind": "appear",
                                         "keepout": {"name": "late", "center": at_28, "semi_axes": [0.02] * 3}}]
    stand = Stand(astrobee, events, fail=1)
    flight = fly(stand, astrobee, ref)
    with_late = [(piece, k) for piece, k in flight.pieces if "late" in k.names]
    first = min(with_late, key=lambda pk: pk[0].t[0])
    assert first[0].t[0] == pytest.approx(2.5) and first[0].t[-1] == pytest.approx(3.0)
    assert min(flown_clearance(piece, k).minimum for piece, k in with_late) < 0.0
    for piece, k in flight.pieces:
        if piece.t[-1] <= 2.5 + 1e-9:
            assert "late" not in k.names
    knew = [(start, end) for start, end, names in stand.tracked if "late" in names]
    assert min(start for start, _ in knew) == pytest.approx(2.5)     # not only from the attempt's end (3 s)
    assert all("late" not in names for start, end, names in stand.tracked if end <= 2.5 + 1e-9)
