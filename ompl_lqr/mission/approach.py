"""How the robot meets each part: the base poses of a scenario's grasp, placement and back-off
(:func:`part_tasks`, what :meth:`Scenario.tasks <ompl_lqr.mission.scenario.Scenario.tasks>` returns).

The end-effector with the arm at ``arm.grasp`` sits at a fixed offset ``o`` from the base centre
(body frame). A part is grasped or placed with the base at ``target - R o``, R = Rz(yaw) Ry(pitch):

* ``pitch`` is the part's ``approach`` (a ``structure.parts`` entry ``{center: [...], approach: up}``):
  ``level`` (0, the default and the paper's: far from the Euler singularity), ``up`` (pi/2: the arm,
  along the body's -x axis, points straight up, the base below the part) or ``down`` (-pi/2: the
  base above). ``up`` and ``down`` are the Euler form's singularity: they need ``attitude_form: so3``.
  The pickup at the printer is always level.
* the yaw is the one of ``approach.yaw_candidates`` evenly spaced angles that leaves the base clear of
  every keep-out active then (placed parts, printer; clearances above ``COMFORT`` rank equal) and
  turned least from ``approach.yaw``, so the robot reaches in from outside the structure. The base
  must also be clear of the keep-outs as the tracking controllers hold them: the MPCs keep the
  printer cube out as its enclosing ellipsoid, which reaches past the cube's faces, and a base pose
  inside it would leave the robot stopped short and the part released centimetres off target.

After a release the base backs off ``approach.retreat`` metres along the arm's direction before the
part becomes a keep-out (at release the base is, unavoidably, inside the part's inflated keep-out):
level, horizontally (climbing ``approach.retreat_rise`` per metre); up / down, straight away from the
part (down / up).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np
from pydantic import model_serializer, model_validator

from ..errors import SceneError
from ..model.rotations import rotation
from ..scene.keepouts import KeepOuts
from ..scene.schema import Spec, Vec3

COMFORT = 0.1          # base clearances above this [m] rank equal when choosing an approach yaw
YAW_WEIGHT = 0.1       # [m / rad]: a turn away from approach.yaw costs this much clearance
APPROACH_PITCH = {"level": 0.0, "up": float(np.pi / 2), "down": float(-np.pi / 2)}


class PartEntry(Spec):
    """One ``structure.parts`` entry: a centre ``[x, y, z]``, or ``{center: [...], approach: ...}``
    (``level`` | ``up`` | ``down``, see the module doc). A level entry is written back as the plain
    centre, so files without approaches read and write as before."""

    center: Vec3
    approach: Literal["level", "up", "down"] = "level"

    @model_validator(mode="before")
    @classmethod
    def _plain_centre(cls, value):
        return {"center": value} if isinstance(value, (list, tuple)) else value

    @model_serializer(mode="plain")
    def _written(self):
        if self.approach == "level":
            return list(self.center)
        return {"center": list(self.center), "approach": self.approach}

    @property
    def pitch(self) -> float:
        return APPROACH_PITCH[self.approach]


@dataclass(frozen=True)
class PartTask:
    """One part's job: fetch it at ``pickup`` (base at ``pick_state``), place it at ``target`` (base at
    ``place_state``, pitched by ``place_pitch``), back off to ``retreat_state``. States are full robot
    states at rest (so3 robot: in the chart the robot had when :func:`part_tasks` ran)."""

    index: int
    layer: int
    target: np.ndarray
    pickup: np.ndarray
    pick_state: np.ndarray
    place_state: np.ndarray
    retreat_state: np.ndarray
    place_pitch: float = 0.0


def check_approaches(scenario) -> None:
    """SceneError for a pitched approach in an Euler scenario (pitch = +-pi/2 is its singularity)."""
    if scenario.attitude_form == "so3" or not scenario.structure.parts:
        return
    for i, entry in enumerate(scenario.structure.parts):
        if entry.approach != "level":
            raise SceneError(f"structure.parts[{i}].approach", entry.approach,
                             f"pitch {entry.pitch:+.4f} rad is the Euler form's singularity (pitch = +-pi/2): "
                             "set attitude_form: so3 to fly it")


def part_tasks(scenario, robot) -> list[PartTask]:
    """Where the base stands to grasp, place and retreat for each part (see the module doc).

    Raises SceneError naming the part when no yaw leaves the base clear of the keep-outs, when
    parts overlap, or when a pose leaves the bounds."""
    sc = scenario
    grasp, retract = sc.arm_joints(robot)
    at_grasp = robot.hover_state(joints=grasp)
    offset = robot.rotation(at_grasp).T @ (robot.end_effector_position(at_grasp) - at_grasp[robot.layout.position])
    targets, layers, pitches = sc.targets(), sc.layers(), sc.approach_pitches()
    _check_parts_apart(targets, sc.part.semi_axes)
    keep = sc.initial_keepouts(margin=sc.planning_margin)   # every pose must be valid for the planners
    held = sc.initial_keepouts().as_ellipsoids()             # ... and reachable by the MPCs (module doc)
    pickup = np.asarray(sc.printer.pickup, dtype=float)
    if not keep.meshes.is_free(pickup, max(sc.part.semi_axes)):
        raise SceneError("printer.pickup", sc.printer.pickup, "the waiting part would overlap the printer cube")
    yaws = np.sort(np.angle(np.exp(1j * (sc.approach.yaw + np.linspace(
        0.0, 2 * np.pi, sc.approach.yaw_candidates, endpoint=False)))))
    tasks = []
    for i, (target, pitch) in enumerate(zip(targets, pitches)):
        field = f"structure.parts[{i}]"
        pick_base, pick_yaw = _reach(sc, pickup, offset, 0.0, yaws, keep, held, "printer.pickup")
        place_base, place_yaw = _reach(sc, target, offset, pitch, yaws, keep, held, field)
        retreat_base = _retreat_point(sc, place_base, target, pitch)
        after = keep.with_part(target, sc.part.matrix(), name=f"part_{i}")
        _check_retreat(sc, keep, after, place_base, retreat_base, i)
        if not sc.bounds.position.contains(retreat_base):
            raise SceneError(field, np.round(retreat_base, 4).tolist(), "a base pose for this part leaves bounds.position")
        tasks.append(PartTask(
            index=i, layer=int(layers[i]), target=target.copy(), pickup=pickup.copy(),
            pick_state=_pose_state(robot, pick_base, 0.0, pick_yaw, grasp),
            place_state=_pose_state(robot, place_base, pitch, place_yaw, grasp),
            retreat_state=_pose_state(robot, retreat_base, pitch, place_yaw, retract), place_pitch=float(pitch)))
        keep = after
    return tasks


def _pose_state(robot, base, pitch: float, yaw: float, joints) -> np.ndarray:
    """A rest state with the base at ``base``, attitude Rz(yaw) Ry(pitch), in the robot's form."""
    euler = (0.0, float(pitch), float(yaw))
    if robot.attitude_form == "euler":
        return robot.hover_state(base, euler, joints)
    return robot.hover_state(base, robot.attitude_coordinates(rotation(np.array(euler))), joints)


def _retreat_point(sc, place_base, target, pitch: float) -> np.ndarray:
    away = place_base - target
    if pitch == 0.0:          # level: horizontally away, climbing retreat_rise per metre
        away[2] = 0.0
        away /= max(np.linalg.norm(away), 1e-12)
        away[2] = sc.approach.retreat_rise
    return place_base + sc.approach.retreat * away / np.linalg.norm(away)


def _check_retreat(sc, keep: KeepOuts, after: KeepOuts, place_base, retreat_base, i: int) -> None:
    line = place_base + np.linspace(0.0, 1.0, 21)[:, None] * (retreat_base - place_base)
    free = np.atleast_1d(keep.is_free(line))
    if not free.all() or not after.is_free(retreat_base):
        where = line[np.argmin(free)] if not free.all() else retreat_base
        hit = (keep.blocking(where) if not free.all() else after.blocking(where)) or ["?"]
        raise SceneError("approach.retreat", sc.approach.retreat,
                         f"backing off from part {i} to {np.round(retreat_base, 3).tolist()} does not "
                         f"clear every keep-out ({hit[0]!r} at {np.round(where, 3).tolist()})")


def _reach(sc, point, offset, pitch: float, yaws, keep: KeepOuts, held, field: str) -> tuple[np.ndarray, float]:
    """The base position and yaw, among ``yaws``, that put the end-effector on ``point`` with the
    base pitched by ``pitch``: clear of every keep-out (clearances above ``COMFORT`` count the same)
    and of the ellipsoids ``held`` (the controllers' view of the printer), and turned as little as
    possible from ``approach.yaw`` (``YAW_WEIGHT``), so the robot flies without turning when it can."""
    cp, sp = np.cos(pitch), np.sin(pitch)
    o = np.array([cp * offset[0] + sp * offset[2], offset[1], -sp * offset[0] + cp * offset[2]])   # Ry(pitch) o
    c, s = np.cos(yaws), np.sin(yaws)
    rotated = np.stack([c * o[0] - s * o[1], s * o[0] + c * o[1], np.full_like(c, o[2])], axis=1)
    bases = np.asarray(point, dtype=float)[None] - rotated
    clearance = np.atleast_1d(keep.clearance(bases)) if len(keep.names) else np.full(len(yaws), np.inf)
    inside = np.array([sc.bounds.position.contains(b) for b in bases])
    reachable = np.atleast_2d(held.values(bases)).min(axis=1) >= 0.0 if len(held) else np.ones(len(yaws), bool)
    turn = np.abs(np.angle(np.exp(1j * (yaws - sc.approach.yaw))))
    ok = inside & (clearance > 0)
    score = np.where(ok & reachable, np.minimum(clearance, COMFORT) - YAW_WEIGHT * turn, -np.inf)
    k = int(np.argmax(score))
    if not np.isfinite(score[k]):
        if ok.any():
            raise SceneError(field, np.round(point, 4).tolist(),
                             "every approach yaw clear of the keep-outs puts the base inside the printer's "
                             "keep-out as the controllers hold it (the cube's enclosing ellipsoid): the robot "
                             "would stop short of the part; move it further from the printer")
        where = "inside bounds.position" if not inside.any() else "clear of the keep-outs"
        k = int(np.argmax(np.where(inside, clearance, -np.inf))) if inside.any() else k
        raise SceneError(field, np.round(point, 4).tolist(),
                         f"no approach yaw puts the base {where} (best clearance {clearance[k]:.3f} m, "
                         f"blocked by {keep.blocking(bases[k]) or 'bounds'})")
    return bases[k], float(yaws[k])


def _check_parts_apart(targets: np.ndarray, semi_axes) -> None:
    """Physical parts must not overlap (conservatively: bounding spheres of the largest semi-axis)."""
    r = max(semi_axes)
    for i in range(len(targets)):
        for j in range(i):
            d = float(np.linalg.norm(targets[i] - targets[j]))
            if d < 2 * r - 1e-9:
                raise SceneError(f"structure.parts[{i}]", np.round(targets[i], 4).tolist(),
                                 f"overlaps part {j} (centres {d:.3f} m apart, parts need {2 * r:.3f} m)")
