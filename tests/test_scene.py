"""Scenes: YAML schema errors name the field, shipped scenes load with free start/goal, growth."""
from __future__ import annotations

import copy

import numpy as np
import pytest
import trimesh
import yaml

from ompl_lqr import resources
from ompl_lqr.errors import SceneError
from ompl_lqr.model import StateLayout
from ompl_lqr.scene import Inflation, Scene, pyramid_layout, shipped_scenes

BASE = {
    "name": "unit",
    "bounds": {"position": {"low": [-1, -1, -1], "high": [4, 4, 4]}},
    "start": {"position": [0, 0, 0]},
    "goal": {"position": [3, 3, 3]},
    "obstacles": {
        "ellipsoids": [{"name": "rock", "center": [1.5, 1.5, 1.5], "semi_axes": [0.2, 0.3, 0.4]}],
        "meshes": [{"name": "printer", "box": [0.5, 0.5, 0.5], "center": [3, 0, 0]}],
    },
}


def with_change(path, value):
    doc = copy.deepcopy(BASE)
    *keys, last = path
    node = doc
    for k in keys:
        node = node[k]
    if value is KeyError:
        del node[last]
    else:
        node[last] = value
    return doc


def rock(**fields):
    return ("obstacles", "ellipsoids", 0), {"name": "rock", "center": [1.5, 1.5, 1.5], **fields}


BAD = [
    ("non-PD P", *rock(P=[[1, 0, 0], [0, -1, 0], [0, 0, 1]]), "obstacles.ellipsoids[0].P"),
    ("asymmetric P", *rock(P=[[1, 0.5, 0], [0, 1, 0], [0, 0, 1]]), "obstacles.ellipsoids[0].P"),
    ("both shapes", *rock(P=np.eye(3).tolist(), semi_axes=[1, 1, 1]), "obstacles.ellipsoids[0]"),
    ("negative semi-axis", *rock(semi_axes=[0.2, -0.1, 0.3]), "obstacles.ellipsoids[0].semi_axes[1]"),
    ("short center", ("obstacles", "ellipsoids", 0, "center"), [1, 2], "obstacles.ellipsoids[0].center[2]"),
    ("NaN center", ("obstacles", "ellipsoids", 0, "center"), [1, float("nan"), 2], "obstacles.ellipsoids[0].center[1]"),
    ("bad motion", *rock(semi_axes=[0.2, 0.2, 0.2], motion={"times": [0, 1], "offsets": [[0, 0, 0]]}),
     "obstacles.ellipsoids[0].motion"),
    ("start in ellipsoid", ("start", "position"), [1.5, 1.5, 1.2], "start.position"),
    ("goal in mesh ball", ("goal", "position"), [3.0, 0.0, 0.45], "goal.position"),
    ("start out of bounds", ("start", "position"), [-2, 0, 0], "start.position"),
    ("negative speed bound", ("bounds", "velocity"), -1, "bounds.velocity[0]"),
    ("goal too fast", ("goal", "velocity"), [0.5, 0, 0], "goal.velocity"),
    ("missing mesh file", ("obstacles", "meshes", 0), {"file": "missing.stl"}, "obstacles.meshes[0].file"),
    ("pitch bound", ("bounds", "attitude"), {"low": [-3, -1.6, -3], "high": [3, 1.0, 3]}, "bounds.attitude"),
    ("non-unit quaternion", ("start", "attitude"), {"quaternion": [0, 0, 1, 1]}, "start.attitude"),
    ("two attitude forms", ("goal", "attitude"), {"rpy": [0, 0, 0], "rotation_vector": [0, 0, 1]}, "goal.attitude"),
    ("inverted bounds", ("bounds", "position"), {"low": [1, 1, 1], "high": [0, 2, 2]}, "bounds.position"),
    ("unknown key", ("obstacles", "spheres"), [], "obstacles.spheres"),
    ("unknown robot", ("robot",), "r2d2", "robot"),
    ("no goal", ("goal",), KeyError, "goal"),
    ("duplicate names", ("obstacles", "meshes", 0, "name"), "rock", "obstacles"),
    ("shrinking safety factor", ("safety_factor",), 0.5, "safety_factor"),
]


@pytest.mark.parametrize("label, path, value, field", BAD, ids=[b[0] for b in BAD])
def test_bad_scenes_name_the_field(label, path, value, field):
    with pytest.raises(SceneError) as info:
        Scene.from_dict(with_change(path, value))
    assert info.value.field == field
    assert field in str(info.value)


def test_blocked_start_names_the_obstacle():
    with pytest.raises(SceneError, match="'rock'"):
        Scene.from_dict(with_change(("start", "position"), [1.5, 1.5, 1.2]))


def test_valid_scene_and_defaults():
    scene = Scene.from_dict(BASE)
    assert scene.robot == "astrobee_arm" and scene.robot_radius == 0.25
    k = scene.keepouts
    assert k.names == ("rock", "printer")
    # the rock is inflated by the robot ball, the printer tested with it
    assert not k.is_free([1.5, 1.5, 1.5 + 0.4 + 0.2])
    assert not k.is_free([3.0, 0.0, 0.25 + 0.2]) and k.is_free([3.0, 0.0, 0.25 + 0.3])
    low, high = scene.bounds.base_box()
    x = scene.start.base_state()
    assert low.shape == high.shape == x.shape == (12,) and np.all((low <= x) & (x <= high))
    full = scene.goal.state(StateLayout(2))
    np.testing.assert_array_equal(full[:3], [3, 3, 3])


def test_pose_attitude_in_any_form_reads_as_roll_pitch_yaw():
    rpy = [0.2, -0.7, 2.5]
    from ompl_lqr.model.rotations import rotation
    from scipy.spatial.transform import Rotation

    R = rotation(np.array(rpy))
    for form in ({"rpy": rpy}, {"quaternion": Rotation.from_matrix(R).as_quat().tolist()},
                 {"rotation_vector": Rotation.from_matrix(R).as_rotvec().tolist()}):
        scene = Scene.from_dict(with_change(("start", "attitude"), form))
        assert np.allclose(scene.start.attitude, rpy, atol=1e-12)


def test_bounds_covering_raises_only_what_a_state_exceeds():
    from ompl_lqr.scene.scene import Bounds

    b = Bounds(position={"low": [0, 0, 0], "high": [1, 1, 1]})
    assert b.covering([0.1, -0.2, 0.0], [0.0, 0.1, -0.1745]) is b        # inside (and on) the limits
    raised = b.covering([0.0, -0.4, 0.1], [0.5, 0.0, 0.0])
    assert raised.velocity == pytest.approx((0.2, 0.42, 0.2))
    assert raised.attitude_rate == pytest.approx((0.525, 0.1745, 0.1745))
    assert raised.position == b.position and b.velocity == (0.2,) * 3     # the original untouched


def test_so3_scenes_take_any_pitch():
    """attitude_form: so3 lifts the Euler form's pitch limits: bounds beyond pi/2 and a goal with the
    arm straight up (pitch = pi/2) load; the same scene in the Euler form names bounds.attitude."""
    doc = with_change(("bounds", "attitude"), {"low": [-4, -4, -4], "high": [4, 4, 4]})
    doc["goal"]["attitude"] = {"rpy": [0.0, np.pi / 2, 0.0]}
    scene = Scene.from_dict({**doc, "attitude_form": "so3"})
    assert np.isclose(scene.goal.attitude[1], np.pi / 2)
    with pytest.raises(SceneError) as info:
        Scene.from_dict(doc)
    assert info.value.field == "bounds.attitude"


@pytest.mark.parametrize("name", shipped_scenes())
def test_shipped_scene_loads_with_free_endpoints(name):
    """Start and goal clear (where moving keep-outs are at t = 0; the goal also for good once every
    schedule has ended) and inside the bounds."""
    from ompl_lqr.scene.clearance import is_moving
    from ompl_lqr.scene.moving import hold_values, split_moving

    scene = Scene.load(name)
    ends = np.array([scene.start.position, scene.goal.position])
    t = 0.0 if is_moving(scene.keepouts) else None
    assert scene.name == name
    assert np.all(scene.keepouts.is_free(ends, t)) and np.all(scene.keepouts.clearance(ends, t) > 0)
    assert scene.bounds.position.contains(ends[0]) and scene.bounds.position.contains(ends[1])
    if t is not None:
        moving = split_moving(scene.keepouts)[1]
        assert hold_values(moving, ends[1:], moving.end_time())[0] >= 0


def test_crossing_and_drifting_part_move_across_the_route_later():
    """crossing: its keep-out is 1 m off the straight route at t = 0 and on it at t ~ 5.5-14.5 s;
    drifting_part: the loose part covers the goal for t ~ 22.6-37.4 s only (sampled every 0.1 s)."""
    t = np.arange(0.0, 80.0, 0.1)
    cross = Scene.load("crossing").keepouts
    mid = np.array([1.5, 0.0, 0.0])
    on_route = t[~cross.is_free(np.repeat(mid[None], t.size, 0), t)]
    assert cross.is_free(np.linspace([0, 0, 0], [3, 0, 0], 61), 0.0).all()
    assert on_route.min() == pytest.approx(5.5, abs=0.11) and on_route.max() == pytest.approx(14.5, abs=0.11)
    drift = Scene.load("drifting_part")
    goal = np.array(drift.goal.position)
    hit = t[~drift.keepouts.is_free(np.repeat(goal[None], t.size, 0), t)]
    assert hit.min() == pytest.approx(22.6, abs=0.11) and hit.max() == pytest.approx(37.4, abs=0.11)
    np.testing.assert_allclose(drift.keepouts.physical.centers[:10], Scene.load("printer_to_site").keepouts.physical.centers)


def test_the_expected_scenes_ship():
    assert {"printer_to_site", "site_to_printer", "narrow_passage", "cluttered", "crossing",
            "drifting_part"} <= set(shipped_scenes())
    assert len(Scene.load("cluttered").keepouts.ellipsoids) == 30
    with pytest.raises(SceneError, match="no shipped scene"):
        Scene.load("moon_base")


def test_paper_legs_use_the_pyramid_layout():
    scene = Scene.load("printer_to_site")
    np.testing.assert_allclose(scene.keepouts.physical.centers, pyramid_layout((2.0, 0.0, 0.0), 0.25), atol=1e-5)
    assert scene.keepouts.meshes.names == ("printer",)


def test_narrow_passage_has_one_gap():
    k = Scene.load("narrow_passage").keepouts
    through = np.linspace([1.0, 0.0, 0.0], [2.0, 0.0, 0.0], 101)
    assert k.is_free(through).all()
    for y, z in [(0.2, 0.0), (0.0, -0.2), (1.0, 1.0), (-1.4, 1.4)]:
        assert not k.is_free([1.5, y, z])


def test_mesh_file_relative_to_scene(tmp_path):
    trimesh.creation.box((0.5, 0.5, 0.5)).export(tmp_path / "printer.stl")
    doc = with_change(("obstacles", "meshes", 0), {"file": "printer.stl", "center": [3, 0, 0]})
    (tmp_path / "scene.yaml").write_text(yaml.safe_dump(doc))
    scene = Scene.from_yaml(tmp_path / "scene.yaml")
    assert not scene.keepouts.is_free([3.0, 0.0, 0.4]) and scene.keepouts.is_free([3.0, 0.0, 0.55])


def test_load_takes_a_shipped_name_or_a_yaml_path(tmp_path):
    shipped = Scene.load("printer_to_site")
    own = tmp_path / "my_scene.yaml"
    own.write_text(resources.scene_file("printer_to_site").read_text())
    for spec in (own, str(own)):
        scene = Scene.load(spec)
        assert scene.name == shipped.name and scene.keepouts.names == shipped.keepouts.names
    with pytest.raises(SceneError, match="cannot read"):            # a path is read, never looked up by name
        Scene.load(tmp_path / "absent.yaml")


def test_scene_and_scenario_share_one_header():
    """Both schemas take their common fields and robot check from scene/schema.py's FileHeader."""
    from ompl_lqr.mission.scenario import Scenario
    from ompl_lqr.scene.schema import FileHeader

    assert issubclass(Scene, FileHeader) and issubclass(Scenario, FileHeader)
    for field in FileHeader.model_fields:
        assert field in Scene.model_fields and field in Scenario.model_fields
    scenario = Scenario.load()
    assert scenario.inflation(0.05) == Inflation(scenario.robot_radius + 0.05, scenario.safety_factor, scenario.k_sigma)
    with pytest.raises(SceneError, match="unknown robot") as err:
        Scene.from_dict(with_change(("robot",), "no_such_robot"))
    assert err.value.field == "robot"


def test_unreadable_files(tmp_path):
    with pytest.raises(SceneError, match="cannot read"):
        Scene.from_yaml(tmp_path / "absent.yaml")
    (tmp_path / "list.yaml").write_text("- 1\n- 2\n")
    with pytest.raises(SceneError, match="mapping"):
        Scene.from_yaml(tmp_path / "list.yaml")


def test_moving_obstacle_blocks_the_goal_later():
    doc = with_change(("obstacles", "ellipsoids", 0), {
        "name": "drifter", "center": [1.0, 1.0, 1.0], "semi_axes": [0.2, 0.2, 0.2],
        "motion": {"times": [0.0, 10.0], "offsets": [[0, 0, 0], [2.0, 2.0, 2.0]]}})
    with pytest.raises(SceneError, match="drifter.*t = 10"):
        Scene.from_dict(doc)
    doc["obstacles"]["ellipsoids"][0]["motion"]["offsets"][1] = [1.0, 0.0, 0.0]
    k = Scene.from_dict(doc).keepouts
    assert not k.is_free([2.0, 1.0, 1.0], t=10.0) and k.is_free([2.0, 1.0, 1.0], t=0.0)


def test_covariance_and_safety_factor_grow_the_keepout():
    plain = Scene.from_dict(BASE).keepouts
    doc = copy.deepcopy(BASE)
    doc["safety_factor"] = 1.2
    doc["obstacles"]["ellipsoids"][0]["covariance"] = (0.01 * np.eye(3)).tolist()
    grown = Scene.from_dict(doc).keepouts
    assert np.all(grown.ellipsoids.semi_axes > plain.ellipsoids.semi_axes)


def test_with_part_grows_by_the_same_rule():
    k = Scene.from_dict(BASE).keepouts
    P = np.eye(3) / 0.1**2
    more = k.with_part([0.0, 2.0, 2.0], P, name="part_0")
    probe = [0.0, 2.0, 2.0 + 0.1 + 0.2]  # outside the part, inside part + robot ball
    assert k.is_free(probe) and not more.is_free(probe)
    assert more.names[:2] == ("rock", "part_0") and len(k.physical) == 1
    np.testing.assert_allclose(more.ellipsoids.semi_axes[1], [0.35, 0.35, 0.35])


def test_pyramid_layout():
    pts = pyramid_layout((2.0, 0.0, 0.0), 0.25)
    assert pts.shape == (10, 3)
    np.testing.assert_allclose(pts[:6].mean(axis=0), [2.0, 0.0, 0.0], atol=1e-12)
    d = np.linalg.norm(pts[:, None] - pts[None], axis=-1)
    assert d[d > 0].min() == pytest.approx(0.25)
    np.testing.assert_allclose(np.sort(pts[:, 2]), np.repeat([0, 0.25 * np.sqrt(2 / 3), 0.5 * np.sqrt(2 / 3)], [6, 3, 1]))
    assert pyramid_layout(levels=4).shape == (20, 3)
