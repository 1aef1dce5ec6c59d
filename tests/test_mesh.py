"""MeshKeepOuts: FCL sphere and robot queries against brute-force box geometry."""
from __future__ import annotations

import numpy as np
import pytest
import trimesh

from ompl_lqr import resources
from ompl_lqr.errors import InputError, SceneError
from ompl_lqr.scene import MeshKeepOuts, MeshObstacle, RobotGeometry
from ompl_lqr.model.rotations import rotation

BOXES = [((0.5, 0.5, 0.5), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)),
         ((0.2, 1.0, 0.4), (1.5, 0.3, -0.2), (0.3, -0.4, 0.8))]


def box_signed_distance(p, size, center, rpy):
    """Exact signed distance from points to a (rotated) solid box, in the box frame."""
    q = (p - np.asarray(center)) @ rotation(rpy)  # world -> box frame: R' (p - c)
    h = 0.5 * np.asarray(size)
    d = np.abs(q) - h
    outside = np.linalg.norm(np.maximum(d, 0.0), axis=1)
    return np.where(np.all(d <= 0, axis=1), d.max(axis=1), outside)


@pytest.fixture
def keepouts():
    return MeshKeepOuts([MeshObstacle.box(s, c, r, name=f"box{i}") for i, (s, c, r) in enumerate(BOXES)])


def reference(points, radius):
    return np.min([box_signed_distance(points, *b) for b in BOXES], axis=0) - radius


@pytest.mark.parametrize("radius", [0.0, 0.25])
def test_sphere_queries_match_brute_force(keepouts, rng, radius):
    pts = rng.uniform(-1.0, 2.5, (400, 3))
    ref = reference(pts, radius)
    clear = np.abs(ref) > 1e-6  # skip grazing contacts, where FCL's tolerance decides
    np.testing.assert_array_equal(keepouts.is_free(pts, radius)[clear], ref[clear] > 0)
    np.testing.assert_allclose(keepouts.clearance(pts, radius), ref, atol=1e-6)
    assert 0 < np.count_nonzero(ref < 0) < len(pts)


def test_single_point_and_blocking(keepouts):
    assert keepouts.is_free([0.0, 0.0, 0.0]) is False
    assert keepouts.is_free([0.0, 0.0, 0.6], radius=0.25) is True
    assert keepouts.blocking([0.0, 0.0, 0.4], radius=0.25) == ["box0"]
    assert keepouts.clearance([0.0, 0.0, 1.0], radius=0.25) == pytest.approx(0.5)
    assert np.isinf(MeshKeepOuts().clearance([0, 0, 0]))
    with pytest.raises(InputError, match="radius"):
        keepouts.is_free([0, 0, 0], radius=-1.0)


def test_mesh_file_is_a_solid_hull(tmp_path, rng):
    path = tmp_path / "printer.stl"
    trimesh.creation.box((0.5, 0.5, 0.5)).export(path)
    from_file = MeshKeepOuts([MeshObstacle.from_file(path, center=(1.0, 0.0, 0.0))])
    box = MeshKeepOuts([MeshObstacle.box((0.5, 0.5, 0.5), (1.0, 0.0, 0.0))])
    pts = rng.uniform(0.0, 2.0, (200, 3))
    np.testing.assert_array_equal(from_file.is_free(pts, 0.1), box.is_free(pts, 0.1))
    assert not from_file.is_free([1.0, 0.0, 0.0], radius=0.05)  # a ball deep inside is caught


@pytest.mark.parametrize("kind", ["box", "hull"])
def test_separating_planes_put_the_solid_behind_and_the_point_beyond(tmp_path, rng, kind):
    """Every plane has all the solid's vertices on n'x <= offset and its point beyond; for a box the
    plane's distance to the point is the exact distance (brute force, the box frame)."""
    size, center, rpy = BOXES[1]
    if kind == "box":
        obstacle = MeshObstacle.box(size, center, rpy)
    else:
        path = tmp_path / "hull.stl"
        trimesh.creation.icosphere(subdivisions=1, radius=0.4).export(path)
        obstacle = MeshObstacle.from_file(path, center=center)
    pts = rng.uniform(-0.5, 3.0, (300, 3))
    pts = pts[MeshKeepOuts([obstacle]).is_free(pts)]
    normals, offsets = obstacle.separating_planes(pts)
    np.testing.assert_allclose(np.linalg.norm(normals, axis=1), 1.0)
    assert np.all(obstacle.mesh.vertices @ normals.T <= offsets + 1e-9)
    gap = np.einsum("ij,ij->i", normals, pts) - offsets
    assert np.all(gap > 0)
    if kind == "box":
        np.testing.assert_allclose(gap, box_signed_distance(pts, size, center, rpy), atol=1e-9)


def test_missing_mesh_file_names_the_path(tmp_path):
    with pytest.raises(SceneError) as info:
        MeshObstacle.from_file(tmp_path / "nope.stl")
    assert info.value.field == "file" and "nope.stl" in str(info.value)


def test_enclosing_ellipsoid_contains_the_box():
    size, center, rpy = BOXES[1]
    corners = MeshObstacle.box(size, center, rpy).mesh.vertices
    ell = MeshKeepOuts([MeshObstacle.box(size, center, rpy)]).enclosing_ellipsoids()
    assert ell.values(corners).max() <= 1e-9


def test_robot_geometry_from_urdf(astrobee):
    geom = RobotGeometry.from_urdf(resources.data_dir() / "robots" / "astrobee_arm.urdf")
    assert geom.links == ("base_link", "arm_proximal_link", "arm_distal_link")
    assert set(geom.links) <= set(astrobee.body_placements(astrobee.hover_state()))


def test_robot_queries_use_every_link(astrobee):
    geom = RobotGeometry.from_urdf(astrobee.urdf)
    placements = astrobee.body_placements(astrobee.hover_state(position=(2.0, 0.0, 0.0)))
    printer = MeshKeepOuts([MeshObstacle.box((0.5, 0.5, 0.5))])
    # base box half-width 0.16 at x = 2: its face is 2 - 0.16 - 0.25 from the printer face; the arm
    # (retracted along -x, 0.155 m beyond the base root) comes closer
    assert printer.robot_is_free(geom, placements)
    arm_tip_x = 2.0 - 0.16 - 0.155
    assert printer.robot_clearance(geom, placements) == pytest.approx(arm_tip_x - 0.25, abs=1e-6)
    # a small block behind the base, reached only by the arm
    behind = MeshKeepOuts([MeshObstacle.box((0.05, 0.05, 0.05), (2.0 - 0.22, 0.0, 0.0))])
    assert not behind.robot_is_free(geom, placements)
    base_only = RobotGeometry(tuple(s for s in geom.shapes if s.link == "base_link"))
    assert behind.robot_is_free(base_only, placements)
    with pytest.raises(InputError, match="arm_distal_link"):
        behind.robot_is_free(geom, {"base_link": np.eye(4), "arm_proximal_link": np.eye(4)})


def test_vectorised_ball_test_matches_fcl_point_by_point(rng):
    """The closed-form box distance and the hull plane bound decide is_free exactly as FCL does."""
    import fcl as _fcl

    from ompl_lqr.scene.mesh import _collides
    box = MeshObstacle.box((0.5, 0.3, 0.8), center=(0.2, -0.1, 0.3), rpy=(0.3, -0.5, 1.1), name="b")
    hull = MeshObstacle(
        "h", _fcl.Convex(np.asarray(box.mesh.convex_hull.vertices) - box.transform[:3, 3], 12,
                         np.hstack([np.full((12, 1), 3), box.mesh.convex_hull.faces]).ravel()),
        np.block([[np.eye(3), box.transform[:3, 3:4]], [np.zeros((1, 3)), np.ones((1, 1))]]), box.mesh.convex_hull)
    pts = rng.uniform(-1.2, 1.2, size=(400, 3)) + box.transform[:3, 3]
    for obstacle in (box, hull):
        keep = MeshKeepOuts([obstacle])
        for radius in (0.0, 0.25):
            ball = _fcl.CollisionObject(_fcl.Sphere(radius), _fcl.Transform())
            ref = []
            for p in pts:                              # plain reference: FCL, one point at a time
                ball.setTranslation(p)
                ref.append(not _collides(keep._objects[0], ball))
            d = keep.clearance(pts, radius)
            decided = np.abs(d) > 1e-6                 # touching within FCL's tolerance is either
            np.testing.assert_array_equal(keep.is_free(pts, radius)[decided], np.array(ref)[decided])
    sd = box.signed_distance_bound(pts)
    np.testing.assert_allclose(sd - 0.25, MeshKeepOuts([box]).clearance(pts, 0.25), atol=2e-4)
