"""The compiled static point test (planning/point_test.py) against the scene's own KeepOuts.is_free
and clearance, point by point."""
import numpy as np
import pytest

from ompl_lqr.planning.point_test import compile_point_test
from ompl_lqr.scene import EllipsoidSet, Scene
from ompl_lqr.scene.clearance import points_clearance
from ompl_lqr.scene.families import make_scene
from ompl_lqr.scene.mesh import MeshKeepOuts, MeshObstacle

SCENES = [Scene.load("printer_to_site"), Scene.load("narrow_passage"), Scene.load("cluttered"),
          make_scene("window_walls", 3), make_scene("bent_tunnel", 4)]


def _points(scene, rng, n=3000):
    low, high = (np.asarray(v, float) for v in (scene.bounds.position.low, scene.bounds.position.high))
    return rng.uniform(low - 0.3, high + 0.3, size=(n, 3))


@pytest.mark.parametrize("scene", SCENES, ids=lambda s: s.name)
def test_free_test_equals_the_scene_rule(scene, rng):
    test = compile_point_test(scene.keepouts)
    assert test is not None
    P = _points(scene, rng)
    want = scene.keepouts.is_free(P)
    got = test(P)
    # the two evaluate the same rule in another order of operations: they may differ only at the boundary
    near = np.abs(points_clearance(scene.keepouts, P)) < 1e-9
    assert np.array_equal(got[~near], want[~near])
    assert want.any() and (~want).any()


@pytest.mark.parametrize("scene", SCENES, ids=lambda s: s.name)
def test_clearance_equals_the_scene_clearance(scene, rng):
    test = compile_point_test(scene.keepouts)
    P = _points(scene, rng, 400)
    got, want = test.clearance(P), points_clearance(scene.keepouts, P)
    out = want > 0          # inside a mesh FCL's penetration depth is itself approximate (~1e-7)
    np.testing.assert_allclose(got[out], want[out], rtol=0, atol=1e-9)
    np.testing.assert_allclose(got[~out], want[~out], rtol=0, atol=1e-5)
    assert out.any() and (~out).any()


def test_bare_ellipsoids_rotated_boxes_and_what_is_not_compiled(rng):
    ells = EllipsoidSet.from_semi_axes([[0.0, 0.0, 0.0], [1.0, 1.0, 0.0]], [[0.3, 0.2, 0.1], [0.2, 0.2, 0.4]],
                                       rpy=[[0.1, 0.2, 0.3], [0.0, 0.0, 0.0]])
    P = rng.uniform(-1, 2, size=(2000, 3))
    np.testing.assert_array_equal(compile_point_test(ells)(P), ells.is_free(P))
    box = MeshKeepOuts([MeshObstacle.box([0.4, 0.3, 0.2], center=[0.5, 0.5, 0.5], rpy=[0.3, -0.2, 0.7])])
    from ompl_lqr.scene.keepouts import KeepOuts
    keep = KeepOuts.build(EllipsoidSet.empty(), box)
    test = compile_point_test(keep)
    want = keep.is_free(P)
    near = np.abs(keep.clearance(P)) < 1e-9
    assert np.array_equal(test(P)[~near], want[~near]) and (~want).any()
    assert compile_point_test(None) is None
    assert compile_point_test(ells.with_obstacle([3, 0, 0], np.eye(3), motion=_motion())) is None


def _motion():
    from ompl_lqr.scene.ellipsoid import Motion

    return Motion.constant_velocity([0.1, 0.0, 0.0])
