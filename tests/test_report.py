"""The mission's written outputs: summary table, trajectory index, report.md, figures."""
from __future__ import annotations

import csv
import io
import json

import numpy as np
import pytest

from ompl_lqr.mission.assembly import AssemblyMission
from ompl_lqr.mission.report import COLUMNS, INDEX_FORMAT, concatenate, csv_table, markdown_table, write_outputs
from ompl_lqr.mission.scenario import Scenario
from ompl_lqr.trajectory import Trajectory
from ompl_lqr.viz.mission_plots import snapshot_times
from test_assembly import perfect_track, straight_plan


@pytest.fixture(scope="module")
def finished(tmp_path_factory, astrobee):
    out = tmp_path_factory.mktemp("report")
    result = AssemblyMission(Scenario.load().with_overrides(parts=2), out, robot=astrobee, planner=straight_plan,
                             tracker=perfect_track, progress=False).run()
    return result, write_outputs(result, astrobee, out, replay_step=2.0)


def test_table_has_a_row_per_leg_and_formats_missing_values(finished):
    result, _ = finished
    legs = [leg.as_dict() for leg in result.legs]
    md = markdown_table(legs).strip().splitlines()
    assert len(md) == 2 + len(legs)
    assert all(line.count("|") == len(COLUMNS) + 1 for line in md)
    rows = list(csv.reader(io.StringIO(csv_table(legs))))
    assert rows[0] == [c[0] for c in COLUMNS] and len(rows) == 1 + len(legs)
    grasp = rows[2]
    assert grasp[2] == "grasp" and grasp[4] == "-"                  # no planning on a grasp
    assert rows[1][7] == "50.0"                                       # smoothing gain 0.5 -> 50.0 %
    head = rows[0]
    assert rows[1][head.index("clear")] == "yes"
    # clearance per body: the carried part only on the printer -> site leg
    for row in rows[1:]:
        assert row[head.index("base [m]")] != "-" and row[head.index("arm [m]")] != "-"
        assert (row[head.index("carried part [m]")] != "-") == (row[2] == "to_place")
        assert row[head.index("closest")].split("/")[0] in ("base", "arm", "part")


def test_index_lists_every_trajectory_file(finished):
    result, _ = finished
    index = json.loads((result.out_dir / "index.json").read_text())
    assert index["format"] == INDEX_FORMAT and len(index["legs"]) == len(result.legs)
    for entry in index["legs"]:
        for kind, path in entry["trajectories"].items():
            assert Trajectory.load(result.out_dir / path).kind == kind
    t0 = [e["t0"] for e in index["legs"]]
    assert t0 == sorted(t0) and t0[0] == 0.0


def test_report_links_existing_figures_and_states_the_checks(finished):
    result, outputs = finished
    report = (result.out_dir / outputs["report"]).read_text()
    assert "status: **complete**" in report and "parts placed: 2 of 2" in report
    assert len(outputs["figures"]) == 4
    for path in outputs["figures"].values():
        assert f"]({path})" in report and (result.out_dir / path).is_file()
    assert report.count("placement error 0.0000 m (ok)") == 2
    assert "replay.html" in report


def test_concatenate_shifts_and_drops_overlaps():
    a = Trajectory(np.array([0.0, 1.0, 2.0]), np.zeros((3, 1)), np.zeros((3, 1)))
    b = Trajectory(np.array([5.0, 6.0]), np.ones((2, 1)), np.zeros((2, 1)))
    c = concatenate([(0.0, a), (2.0, b)])
    np.testing.assert_allclose(c.t, [0.0, 1.0, 2.0, 3.0])
    np.testing.assert_allclose(c.x[:, 0], [0, 0, 0, 1])


def test_snapshot_times_follow_the_mission(finished):
    result, _ = finished
    times = snapshot_times(result.timeline)
    assert times[0] < times[1] < times[2]
    assert times[3] == pytest.approx(result.timeline.parts[1].released_at)   # both parts in the bottom layer
    assert times[4] is None                                                 # no second layer in 2 parts
    assert times[5] == pytest.approx(result.timeline.end_time)
