"""The geometric corridor: a free polyline through narrow passages, deterministic in its seed."""
import numpy as np
import pytest

from ompl_lqr.errors import InputError
from ompl_lqr.planning.corridor import Corridor, find_corridor
from ompl_lqr.planning.problem import PlanningProblem
from ompl_lqr.scene import Scene
from ompl_lqr.scene.families import make_scene


def _search(problem, seed, **kw):
    ck = problem.checker
    return find_corridor(ck.points_free, ck.segments_free, problem.start[:3], problem.goal[:3],
                         problem.space.low[:3], problem.space.high[:3], rng=np.random.default_rng(seed), **kw)


@pytest.mark.parametrize("scene", [Scene.load("narrow_passage"), make_scene("window_walls", 2), make_scene("gates", 1)])
def test_corridor_is_free_and_joins_start_to_goal(scene):
    problem = PlanningProblem.from_scene(scene)
    c = _search(problem, 0)
    assert c is not None
    np.testing.assert_array_equal(c.points[0], problem.start[:3])
    np.testing.assert_array_equal(c.points[-1], problem.goal[:3])
    # independent check: every segment sampled at the planner's motion resolution (what the planner's
    # checks promise; the corridor only guides sampling) against the keep-outs directly
    k, res = scene.keepouts, problem.checker.resolution
    for a, b in zip(c.points[:-1], c.points[1:]):
        s = np.linspace(0.0, 1.0, max(2, int(np.ceil(np.linalg.norm(b - a) / res)) + 1))[:, None]
        assert k.is_free(a + s * (b - a)).all()


def test_same_seed_same_corridor_and_sampling():
    problem = PlanningProblem.from_scene(Scene.load("narrow_passage"))
    a, b = _search(problem, 4), _search(problem, 4)
    np.testing.assert_array_equal(a.points, b.points)
    rng = np.random.default_rng(0)
    pts = np.array([a.sample(rng, 0.0) for _ in range(200)])
    fr = np.array([a.progress(p) for p in pts])
    assert fr.min() >= 0.0 and fr.max() <= 1.0
    # a zero-spread sample lies on the polyline: its distance to the nearest segment is ~0
    for p in pts[:20]:
        assert min(_dist_to_segment(p, u, v) for u, v in zip(a.points[:-1], a.points[1:])) < 1e-9


def test_walled_in_goal_has_no_corridor():
    problem = PlanningProblem.from_scene(Scene.load("narrow_passage"))
    ck = problem.checker
    blocked = lambda A, B: np.zeros(len(A), bool)             # noqa: E731 - every motion blocked
    assert find_corridor(ck.points_free, blocked, problem.start[:3], problem.goal[:3], problem.space.low[:3],
                         problem.space.high[:3], rng=np.random.default_rng(0), max_iterations=50) is None


def test_bad_input():
    with pytest.raises(InputError, match="corridor.points"):
        Corridor(np.zeros((1, 3)))


def _dist_to_segment(p, a, b):
    d = b - a
    w = np.clip((p - a) @ d / max(d @ d, 1e-300), 0.0, 1.0)
    return float(np.linalg.norm(a + w * d - p))
