"""The benchmark's scenes and views (bench/scenes.py): every scene shipped, keep-outs frozen at
t = 0, the swept cover of a moving keep-out (checked by brute force), the flown clearance at the
trajectory's own times (against a dense brute-force check)."""
from __future__ import annotations

import numpy as np
import pytest

from ompl_lqr.bench.scenes import (BENCH_SCENES, flown_clearance, frozen_ellipsoids, load_scene, planning_problem,
                                   static_keepouts, swept_ellipsoids, views_of)
from ompl_lqr.errors import InputError
from ompl_lqr.trajectory import Trajectory


@pytest.mark.parametrize("name", BENCH_SCENES)
def test_every_bench_scene_loads(name):
    scene = load_scene(name)
    assert scene.name == name


def test_moving_start_flies_at_the_keep_out():
    pr = planning_problem(load_scene("moving_start"))
    v = pr.start[6:9]
    assert 0.15 <= np.linalg.norm(v) <= 0.2
    ahead = pr.start[:3] + np.outer(np.linspace(0, 1, 50), v / np.linalg.norm(v))
    assert not pr.checker.points_free(ahead).all()          # straight on is into the keep-out


def test_frozen_and_swept_views():
    scene = load_scene("crossing")
    assert views_of(scene, ("motion", "frozen", "swept")) == ["motion", "frozen", "swept"]
    assert views_of(load_scene("printer_to_site"), ("motion", "swept")) == ["motion"]
    ells = scene.keepouts.ellipsoids
    frozen = frozen_ellipsoids(ells)
    assert not frozen.has_motion
    np.testing.assert_array_equal(frozen.centers, ells.centers_at(0.0)[0])
    swept = swept_ellipsoids(ells)
    assert not swept.has_motion and len(swept) > 2
    # brute force: points of the moving keep-out at 400 times are inside the swept cover
    rng = np.random.default_rng(0)
    L = np.linalg.cholesky(np.linalg.inv(ells.P[0]))
    for t in np.linspace(0.0, ells.end_time() + 2.0, 400):
        d = rng.normal(size=(64, 3))
        d *= rng.uniform(0, 1, (64, 1)) ** (1 / 3) / np.linalg.norm(d, axis=1, keepdims=True)
        pts = ells.centers_at(t)[0, 0] + d @ L.T
        assert not ells.is_free(pts, t).any()
        assert not swept.is_free(pts).any()
    with pytest.raises(InputError, match="view"):
        static_keepouts(scene.keepouts, "nope")


def test_planning_problem_views_of_a_moving_scene():
    scene = load_scene("crossing")
    motion, swept = planning_problem(scene, "motion"), planning_problem(scene, "swept")
    frozen = planning_problem(scene, "frozen")
    np.testing.assert_array_equal(frozen.checker.keepouts.ellipsoids.centers, scene.keepouts.ellipsoids.centers_at(0.0)[0])
    assert not frozen.checker.keepouts.ellipsoids.has_motion
    on_route = np.array([[1.5, 0.0, 0.0]])
    assert swept.checker.points_free(on_route).sum() == 0      # the sweep covers the route
    assert len(swept.checker.keepouts.ellipsoids) > len(scene.keepouts.ellipsoids)
    np.testing.assert_array_equal(motion.start, swept.start)


def test_flown_clearance_uses_the_trajectory_times():
    scene = load_scene("crossing")
    keep = scene.keepouts
    t = np.linspace(0.0, 24.0, 241)
    x = np.zeros((t.size, 16))
    x[:, 0] = 1.5                                  # hover on the route where the part crosses (t in [5.5, 14.5] s)
    hovering = Trajectory(t, x, np.zeros((t.size, 6)))
    brute = min(float(np.min(keep.clearance(x[i:i + 1, :3], ti))) for i, ti in enumerate(t))
    assert flown_clearance(hovering, keep) == pytest.approx(brute, abs=1e-9) and brute < 0
    early = Trajectory(t[:50], x[:50], np.zeros((50, 6)))     # gone (t < 5 s) before the part arrives
    assert flown_clearance(early, keep) > 0


def test_a_view_that_covers_the_goal_is_skipped_with_the_reason(caplog):
    """drifting_part: the part's sweep covers the goal it drifts over, so the swept view is no
    planning problem; the bench keeps the other views instead of stopping."""
    scene = load_scene("drifting_part")
    with pytest.raises(InputError, match="goal"):
        planning_problem(scene, "swept")
    with caplog.at_level("WARNING"):
        assert views_of(scene, ("motion", "frozen", "swept")) == ["motion", "frozen"]
    assert "view swept skipped" in caplog.text and "goal" in caplog.text
