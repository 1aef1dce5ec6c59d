"""The mission's clearance check of the whole robot (base ball, arm links, carried part) and the
planning scene's carried-part keep-outs (mission/acceptance.py, mission/margins.py)."""
from __future__ import annotations

import fcl
import numpy as np
import pytest

from ompl_lqr.mission.acceptance import RobotBodies, SphereCover, flown_clearance
from ompl_lqr.mission.margins import distinct_offsets, held_part_obstacles
from ompl_lqr.mission.scenario import Scenario
from ompl_lqr.scene import EllipsoidSet, Inflation, KeepOuts, MeshKeepOuts, MeshObstacle
from ompl_lqr.scene.mesh import CollisionShape, RobotGeometry
from ompl_lqr.trajectory import Trajectory

YAW_PLUS_Y = -np.pi / 2          # heading that points the Astrobee arm along +y


@pytest.fixture(scope="module")
def bodies(astrobee):
    return RobotBodies.from_robot(astrobee)


def still(astrobee, position, yaw, joints=(0.0, 0.0), n=3) -> Trajectory:
    x = astrobee.hover_state(position, (0.0, 0.0, yaw), joints)
    return Trajectory(np.arange(n, dtype=float), np.repeat(x[None], n, axis=0), np.zeros((n, astrobee.nu)), {})


def printer_keepouts() -> KeepOuts:
    return KeepOuts.build(EllipsoidSet.empty(), MeshKeepOuts([MeshObstacle.box((0.5,) * 3, (0.0, 0.5, 0.0), name="printer")]),
                          Inflation(robot_radius=0.25, safety_factor=1.2))


def part_keepouts(center, semi_axes=(0.1, 0.1, 0.1)) -> KeepOuts:
    return KeepOuts.build(EllipsoidSet.from_semi_axes([center], semi_axes, names=["part_0"]), None,
                          Inflation(robot_radius=0.25, safety_factor=1.2))


def test_sphere_cover_contains_every_collision_shape(bodies, rng):
    assert set(bodies.cover.links) == {"arm_proximal_link", "arm_distal_link"}
    for shape in bodies.arm.shapes:
        g = shape.geometry
        assert isinstance(g, fcl.Cylinder)
        # random points of the solid cylinder, in the link frame
        r = g.radius * np.sqrt(rng.uniform(size=2000))
        phi = rng.uniform(0, 2 * np.pi, 2000)
        local = np.column_stack([r * np.cos(phi), r * np.sin(phi), rng.uniform(-0.5, 0.5, 2000) * g.lz])
        pts = local @ shape.origin[:3, :3].T + shape.origin[:3, 3]
        mine = np.array(bodies.cover.links) == shape.link
        d = np.linalg.norm(pts[:, None] - bodies.cover.centers[mine][None], axis=2) - bodies.cover.radii[mine][None]
        assert (d.min(axis=1) <= 1e-12).all()
    box = SphereCover.from_geometry(RobotGeometry((CollisionShape("b", fcl.Box(0.32, 0.32, 0.64), np.eye(4)),)))
    assert len(box) == 2 and box.radii[0] == pytest.approx(np.sqrt(3) * 0.16)


def test_arm_in_the_printer_is_detected_while_the_base_ball_is_clear(astrobee, bodies):
    # base 0.26 m from the printer face (ball clear by 1 cm), arm pointing at it: the tip 5.5 cm inside
    flown = still(astrobee, (0.0, -0.01, 0.0), YAW_PLUS_Y)
    report = flown_clearance(flown, printer_keepouts(), robot=astrobee, bodies=bodies)
    assert report.body_minimum("base") == pytest.approx(0.01, abs=1e-6)
    assert report.body_minimum("arm") < -0.04
    assert not report.ok and report.closest_body == "arm" and report.closest == "printer"
    d = report.as_dict()
    assert d["base_m"] > 0 > d["arm_m"] and d["part_m"] is None and d["clear"] is False
    # the base-only check (no robot) misses it
    assert flown_clearance(flown, printer_keepouts()).ok
    # turned away, the same base position is clear for the arm too
    assert flown_clearance(still(astrobee, (0.0, -0.01, 0.0), np.pi / 2), printer_keepouts(), robot=astrobee,
                           bodies=bodies).ok


def test_arm_in_a_placed_part_is_detected(astrobee, bodies):
    keep = part_keepouts((0.0, 0.40, 0.0))       # base ball clear by 3 cm, arm tip reaches 0.315 > 0.28
    report = flown_clearance(still(astrobee, (0.0, 0.0, 0.0), YAW_PLUS_Y), keep, robot=astrobee, bodies=bodies)
    assert report.body_minimum("base") == pytest.approx(0.03, abs=1e-6)
    assert report.closest_body == "arm" and report.closest == "part_0" and not report.ok


def test_carried_part_is_checked_only_when_given(astrobee, bodies):
    grasp = (np.pi / 4, 0.0)
    ee = astrobee.end_effector_position(astrobee.hover_state((0, 0, 0), (0, 0, YAW_PLUS_Y), grasp))
    keep = part_keepouts(ee + np.array([0.0, 0.15, 0.0]))   # carried 0.1 + placed 0.12 > 0.15 apart
    flown = still(astrobee, (0.0, 0.0, 0.0), YAW_PLUS_Y, grasp)
    empty = flown_clearance(flown, keep, robot=astrobee, bodies=bodies)
    held = flown_clearance(flown, keep, robot=astrobee, bodies=bodies, carried=(0.1, 0.1, 0.1))
    assert "part" not in empty.per_body
    assert held.body_minimum("part") == pytest.approx(0.15 - 0.22, abs=1e-9)   # spheres: the bound is exact
    assert held.closest_body == "part" and not held.ok


@pytest.mark.parametrize("semi, tight", [((0.1, 0.1, 0.1), 0.01), ((0.1, 0.15, 0.08), None)])
def test_sphere_cover_is_a_lower_bound_of_exact_fcl(astrobee, bodies, rng, semi, tight):
    """Reference: exact FCL distance between the arm shapes and the safety-scaled part ellipsoid.
    For round parts (the shipped ones) the bound is within the cover's slack; for elongated ones the
    ellipsoid clearance bound, (sqrt(q) - 1) a_min, is looser far out, but still a lower bound."""
    semi = np.array(semi)
    center = np.array([0.0, 0.45, 0.0])
    keep = part_keepouts(center, semi)
    T = np.eye(4)
    T[:3, 3] = center
    exact_part = MeshKeepOuts([MeshObstacle("part_0", fcl.Ellipsoid(*(1.2 * semi)), T, None)])
    for _ in range(15):
        q = rng.uniform([0.0, -0.8], [1.2, 0.8])
        yaw = YAW_PLUS_Y + rng.uniform(-0.4, 0.4)
        flown = still(astrobee, rng.uniform(-0.05, 0.05, 3), yaw, q, n=1)
        mine = flown_clearance(flown, keep, robot=astrobee, bodies=bodies).body_minimum("arm")
        exact = exact_part.robot_clearance(bodies.arm, astrobee.body_placements(flown.x[0]))
        if exact > 0:
            assert mine <= exact + 1e-6
            if tight:
                assert mine >= exact - tight
        else:              # a touching arm is always reported as touching
            assert mine <= 0


def test_dense_state_sampling_catches_an_arm_sweep_between_samples(astrobee, bodies):
    # two samples, both with the arm pointing away from the printer; in between the base turns and
    # the arm sweeps through the printer
    x0 = astrobee.hover_state((0.0, -0.01, 0.0), (0.0, 0.0, 0.0))
    x1 = astrobee.hover_state((0.0, -0.01, 0.0), (0.0, 0.0, -np.pi + 1e-3))
    flown = Trajectory(np.array([0.0, 1.0]), np.stack([x0, x1]), np.zeros((2, astrobee.nu)), {})
    ends = [flown_clearance(still(astrobee, (0.0, -0.01, 0.0), yaw), printer_keepouts(), robot=astrobee,
                            bodies=bodies).ok for yaw in (0.0, -np.pi + 1e-3)]
    assert all(ends)
    report = flown_clearance(flown, printer_keepouts(), step=0.01, robot=astrobee, bodies=bodies)
    assert report.samples > 50 and report.closest_body == "arm" and not report.ok


def test_held_part_obstacles_contain_the_wanted_set_after_scene_inflation(rng):
    placed = EllipsoidSet.from_semi_axes([[1.0, 0.5, 0.0], [0.3, 0.2, 0.1]], [[0.1, 0.1, 0.1], [0.2, 0.12, 0.5]],
                                         rpy=[[0, 0, 0], [0.3, -0.2, 0.7]], names=["part_0", "part_1"])
    d = np.array([0.0, 0.27, -0.11])
    sf, r_carried, margin, R = 1.2, 0.1, 0.05, 0.30
    entries = held_part_obstacles(placed, [d], safety_factor=sf, carried_radius=r_carried, margin=margin, plan_radius=R)
    assert [e["name"] for e in entries] == ["part_0_held0", "part_1_held0"]
    phantom = Inflation(robot_radius=R, safety_factor=sf).apply(
        EllipsoidSet(np.array([e["center"] for e in entries]), np.array([e["P"] for e in entries]), ("a", "b")))
    # points of (part scaled by sf) + ball(r_carried + margin), shifted by -d: inside the phantom
    for i in range(len(placed)):
        scaled = placed.scaled(sf)
        L = np.linalg.cholesky(np.linalg.inv(scaled.P[i]))
        u = rng.normal(size=(500, 3))
        u /= np.linalg.norm(u, axis=1, keepdims=True)
        surface = scaled.centers[i] + u @ L.T
        n = surface - scaled.centers[i]
        normal = np.linalg.solve(L @ L.T, n.T).T
        normal /= np.linalg.norm(normal, axis=1, keepdims=True)
        wanted = surface + (r_carried + margin) * normal - d            # the outer parallel surface
        v = phantom.values(wanted)[:, i]
        assert (v <= 1e-9).all()
    assert len(distinct_offsets([d, d + 0.001, d + 0.1])) == 2


def test_shipped_scenario_poses_clear_the_planning_margin(astrobee):
    sc = Scenario.load()
    assert sc.planning_margin > 0
    keep = sc.initial_keepouts(margin=sc.planning_margin)
    for task in sc.tasks(astrobee):
        assert keep.is_free(task.pick_state[:3])
        keep = keep.with_part(task.target, sc.part.matrix(), name=f"part_{task.index}")
