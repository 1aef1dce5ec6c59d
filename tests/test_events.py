"""Scenario events (ompl_lqr/mission/events.py): the schema and its checks, applying an appear and a
drift to the keep-outs (against plain arithmetic), clocks (shifted, settled) and the schedule."""
from __future__ import annotations

import numpy as np
import pytest

from ompl_lqr.errors import InputError, SceneError
from ompl_lqr.mission.events import EventSchedule, EventSpec, apply_event, event_time, settled, shifted
from ompl_lqr.mission.scenario import Scenario
from ompl_lqr.scene import EllipsoidSet, KeepOuts
from ompl_lqr.scene.keepouts import Inflation

APPEAR = {"at": 2.0, "kind": "appear", "keepout": {"name": "debris", "center": [1.0, 0.0, 0.0],
                                                   "semi_axes": [0.1, 0.2, 0.1]}}
DRIFT = {"at": 5.0, "kind": "drift", "keepout": {"name": "debris", "velocity": [0.1, 0.0, -0.05], "duration": 4.0}}


def scenario_with(*events, parts: int = 2) -> Scenario:
    doc = Scenario.load().with_overrides(parts=parts).to_dict()
    doc["events"] = list(events)
    return Scenario.from_dict(doc, "test")


def keepouts() -> KeepOuts:
    return KeepOuts.build(EllipsoidSet.empty(), inflation=Inflation(0.25, 1.2, 3.0))


def test_shipped_example_loads_with_one_event_of_each_kind():
    sc = Scenario.load("pyramid_replan")
    assert [ev.kind for ev in sc.events] == ["appear", "drift"]
    assert sc.replanning.iterations >= 1 and sc.replanning.budget > 0


@pytest.mark.parametrize("change, field", [
    (lambda a, d: ({**a, "keepout": {k: v for k, v in a["keepout"].items() if k != "center"}}, d),
     "events[0].keepout.center"),
    (lambda a, d: ({**a, "keepout": {**a["keepout"], "velocity": [0, 0, 0]}}, d), "events[0].keepout.velocity"),
    (lambda a, d: (a, {**d, "keepout": {**d["keepout"], "name": "nothing"}}), "events[1].keepout.name"),
    (lambda a, d: (a, {**d, "keepout": {k: v for k, v in d["keepout"].items() if k != "duration"}}),
     "events[1].keepout.duration"),
    (lambda a, d: ({**a, "keepout": {**a["keepout"], "name": "part_0"}}, d), "events[0].keepout.name"),
    (lambda a, d: ({**a, "keepout": {**a["keepout"], "name": "printer"}}, d), "events[0].keepout.name"),
    (lambda a, d: ({**a, "leg": 8}, d), "events[0].leg"),
    (lambda a, d: ({**a, "kind": "explode"}, d), "events[0].kind"),
    (lambda a, d: ({**a, "at": -1.0}, d), "events[0].at"),
])
def test_bad_events_name_the_field(change, field):
    with pytest.raises(SceneError) as err:
        scenario_with(*change(APPEAR, DRIFT))
    assert err.value.field == field


def test_a_drift_of_a_placed_part_is_allowed_and_checked_when_it_happens():
    sc = scenario_with({**DRIFT, "keepout": {**DRIFT["keepout"], "name": "part_1"}})
    with pytest.raises(InputError) as err:              # part_1 is not placed at that time
        apply_event(keepouts(), sc.events[0], 5.0, index=0)
    assert err.value.field == "events[0].keepout.name"


def test_appear_then_drift_moves_the_inflated_keepout_by_velocity_times_time():
    appear, drift = EventSpec.model_validate(APPEAR), EventSpec.model_validate(DRIFT)
    keep = apply_event(keepouts(), appear, 2.0)
    assert keep.names == ("debris",) and not keep.ellipsoids.has_motion
    plain = EllipsoidSet.from_semi_axes([[1.0, 0.0, 0.0]], [0.1, 0.2, 0.1]).scaled(1.2).inflated(0.25)
    np.testing.assert_allclose(keep.ellipsoids.P, plain.P, atol=1e-12)
    moved = apply_event(keep, drift, 5.0)
    v = np.array([0.1, 0.0, -0.05])
    for t in (0.0, 5.0, 6.5, 9.0, 30.0):
        expect = np.array([1.0, 0.0, 0.0]) + v * min(max(t - 5.0, 0.0), 4.0)
        for ells in (moved.physical, moved.ellipsoids):
            np.testing.assert_allclose(ells.centers_at(t)[0, 0], expect, atol=1e-12)
    again = apply_event(moved, drift, 7.0)               # a second drift starts where the first got to
    np.testing.assert_allclose(again.physical.centers_at(7.0)[0, 0], [1.2, 0.0, -0.1], atol=1e-12)
    np.testing.assert_allclose(again.physical.centers_at(20.0)[0, 0], [1.6, 0.0, -0.3], atol=1e-12)


def test_shifted_and_settled_clocks():
    keep = apply_event(apply_event(keepouts(), EventSpec.model_validate(APPEAR), 2.0),
                       EventSpec.model_validate(DRIFT), 5.0)
    local = shifted(keep, -3.0)                          # a leg starting at mission time 3
    for t in (0.0, 2.5, 4.0, 8.0):
        np.testing.assert_allclose(local.ellipsoids.centers_at(t), keep.ellipsoids.centers_at(t + 3.0), atol=1e-12)
    assert settled(keep, 8.9).ellipsoids.has_motion       # still drifting
    still = settled(keep, 9.0)
    assert not still.ellipsoids.has_motion
    np.testing.assert_allclose(still.ellipsoids.centers[0], keep.ellipsoids.centers_at(9.0)[0, 0], atol=1e-12)


def test_schedule_resolves_leg_relative_times_on_the_control_grid_in_time_order():
    events = [EventSpec.model_validate({**APPEAR, "at": 0.55, "leg": 2}), EventSpec.model_validate({**DRIFT, "at": 3.0})]
    schedule = EventSchedule(events, dt=0.1)
    assert event_time(events[0], {}) == np.inf
    assert [d[0] for d in schedule.due(100.0)] == [1]        # leg 2 has not started: only the absolute one
    schedule.start_leg(2, 1.0)
    due = schedule.due(100.0)
    assert [d[0] for d in due] == [0, 1] and due[0][2] == pytest.approx(1.6)   # 1.55 rounded up to the grid
    keep = schedule.up_to(keepouts(), 2.0)
    assert keep.names == ("debris",) and schedule.applied == {0} and schedule.pending
    assert schedule.log == [{"event": 0, "kind": "appear", "keepout": "debris", "time_s": pytest.approx(1.6)}]
