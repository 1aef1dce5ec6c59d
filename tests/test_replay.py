"""The offline HTML replay: its embedded data (parsed back out of the HTML) and, where headless
Chromium is installed, that the page actually draws."""
from __future__ import annotations

import re
import shutil
import subprocess

import numpy as np
import pytest

from ompl_lqr.mission.assembly import AssemblyMission
from ompl_lqr.mission.scenario import Scenario
from ompl_lqr.viz.replay import FORMAT, STATUS_CODES, build_payload, extract_payload, write_replay
from test_assembly import perfect_track, straight_plan


@pytest.fixture(scope="module")
def mission(tmp_path_factory, astrobee):
    sc = Scenario.load().with_overrides(parts=2)
    out = tmp_path_factory.mktemp("replay")
    return AssemblyMission(sc, out, robot=astrobee, planner=straight_plan, tracker=perfect_track,
                           progress=False).run()


@pytest.fixture(scope="module")
def html_file(mission, astrobee):
    payload = build_payload(mission.timeline, astrobee, mission.scenario, mission.trajectories, frame_step=0.5)
    return write_replay(mission.out_dir / "replay.html", payload)


def test_payload_round_trips_through_the_html(html_file, mission, astrobee):
    html = html_file.read_text()
    data = extract_payload(html)
    assert data["format"] == FORMAT and data["scenario"] == mission.scenario.name
    frames = len(data["times"])
    assert frames > 10 and np.all(np.diff(data["times"]) > 0)
    assert np.asarray(data["base"]).shape == (frames, 12)
    assert np.asarray(data["parts"]["centers"]).shape == (frames, 2, 3)
    # the robot in frame k is where the mission's timeline says (plain re-evaluation)
    for k in (0, frames // 3, frames - 1):
        x = mission.timeline.state_at(data["times"][k])
        T = astrobee.body_placements(x)["base_link"]
        np.testing.assert_allclose(data["base"][k][:3], T[:3, 3], atol=1e-3)
        np.testing.assert_allclose(np.reshape(data["base"][k][3:], (3, 3)), T[:3, :3], atol=1e-3)
        np.testing.assert_allclose(data["arm"][k][-1], astrobee.end_effector_position(x), atol=1e-3)
    # parts: waiting at the printer first, both placed on their targets at the end
    assert data["parts"]["status"][0][0] == STATUS_CODES["waiting"]
    assert data["parts"]["status"][-1] == [STATUS_CODES["placed"]] * 2
    np.testing.assert_allclose(data["parts"]["centers"][-1], mission.scenario.targets(), atol=1e-3)
    kinds = {p["kind"] for p in data["paths"]}
    assert kinds == {"planned", "smoothed", "flown"}
    assert len(data["legs"]) == 8


def test_html_is_self_contained(html_file):
    html = html_file.read_text()
    assert not re.search(r"<script[^>]+src=", html)          # no external scripts
    assert not re.search(r"<link[^>]+href=\"?https?:", html)  # no external style sheets
    assert "Plotly" in html and len(html) > 1_000_000         # plotly.js is inlined
    assert html.count('id="mission-data"') == 1


def test_json_cannot_close_the_script_tag(tmp_path, mission, astrobee):
    payload = build_payload(mission.timeline, astrobee, mission.scenario, frame_step=2.0)
    payload["scenario"] = "evil</script><script>alert(1)</script>"
    html = write_replay(tmp_path / "r.html", payload).read_text()
    assert extract_payload(html)["scenario"] == payload["scenario"]


def _chromium() -> str | None:
    return shutil.which("chromium") or shutil.which("chromium-browser")


@pytest.mark.browser
def test_replay_renders_in_headless_chromium(html_file, tmp_path):
    flags = [_chromium(), "--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
             "--disable-component-update", "--disable-sync", "--no-first-run", f"--user-data-dir={tmp_path / 'profile'}"]
    url = html_file.resolve().as_uri()
    dom = subprocess.run(flags + ["--virtual-time-budget=10000", "--dump-dom", url],
                         capture_output=True, text=True, timeout=120).stdout
    assert 'data-replay-status="ready"' in dom, dom[-2000:]
    frames = re.search(r'data-frames="(\d+)"', dom)
    assert frames and int(frames.group(1)) == len(extract_payload(html_file.read_text())["times"])
    assert "main-svg" in dom                                   # plotly drew its figure
    shot = tmp_path / "replay.png"
    subprocess.run(flags + ["--virtual-time-budget=10000", "--window-size=1200,800", f"--screenshot={shot}", url],
                   capture_output=True, timeout=120)
    assert shot.is_file() and shot.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_a_placed_part_that_drifts_is_drawn_where_the_drift_takes_it(mission, astrobee):
    """A drift event on placed part 0 (mission clock, after its release): the replay draws the part
    at its placed centre before the drift and moved by velocity x time during it (and then where it
    stopped); it is not drawn a second time among the event keep-outs."""
    from types import SimpleNamespace

    from ompl_lqr.mission.events import EventSpec
    from ompl_lqr.mission.report import event_keepouts

    part = mission.timeline.parts[0]
    start = part.released_at + 2.0
    v = np.array([0.01, -0.02, 0.005])
    drift = EventSpec(at=start, kind="drift", keepout={"name": "part_0", "velocity": v.tolist(), "duration": 4.0})
    result = SimpleNamespace(events=[{"event": 0, "time_s": start}], timeline=mission.timeline,
                             scenario=SimpleNamespace(events=[drift], part=mission.scenario.part))
    payload = build_payload(mission.timeline, astrobee, mission.scenario, frame_step=0.5,
                            keepouts=event_keepouts(result))
    t = np.array(payload["times"])
    centers = np.array(payload["parts"]["centers"])[:, 0]
    status = np.array(payload["parts"]["status"])[:, 0]
    placed = status == STATUS_CODES["placed"]
    expected = part.placed_at + v * np.clip(t - start, 0.0, 4.0)[:, None]
    assert placed.any() and (t[placed] > start + 4.0).any()
    np.testing.assert_allclose(centers[placed], expected[placed], atol=1e-4)
    assert payload["keepouts"] == []
