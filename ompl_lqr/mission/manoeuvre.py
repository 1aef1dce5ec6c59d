"""An attitude manoeuvre file: a free flyer turning (or recovering) from a start to a goal pose,
flown by any controller on the plant; ``data/manoeuvres/*.yaml`` are the shipped ones (a tumble
recovery, a 180-degree pitch flip, a 60-degree turn, a reach straight up). Schema (pydantic,
unknown keys rejected, errors are :class:`~ompl_lqr.errors.SceneError` naming the dotted field)::

    name: pitch_flip
    robot: astrobee_arm
    attitude_form: so3          # so3 (rotation vector + body rates) or euler (the paper's ZYX angles)
    chart: midway               # so3 chart centre: start | goal | midway (half-way along the slerp)
    start: {position: [0, 0, 0], attitude: {rpy: [0, 0, 0]}, angular_velocity: [0, 0, 0]}
    goal: {attitude: {rotation_vector: [0, 3.141593, 0]}}   # position/attitude default to the start's
    duration: 40.0              # s: the rest-to-rest move (quintic progress, slerp attitude)
    settle: 5.0                 # s flown after the move (the hover)
    controller: {dt: 0.1, horizon: 10, options: {}}
    tolerance: {attitude: 0.01, position: 0.01, rate: 0.005}   # rad, m, rad/s: when it counts as done

Attitudes take any form of :class:`~ompl_lqr.scene.attitude_input.AttitudeSpec` (rpy, quaternion,
rotation vector; any pitch). ``start.angular_velocity`` is the body rate [rad/s]: a tumble.
``end_effector_target`` (optional, world [m]): the goal position is then where the base must be for
the end-effector (arm at ``start.joints``) to sit on that point at the goal attitude.
"""
from __future__ import annotations

import time
from pathlib import Path
from typing import Any, Literal

import numpy as np
from pydantic import ValidationError

from .. import resources
from ..errors import SceneError
from ..model import RobotModel, so3
from ..model.rotations import rate_matrix
from ..scene.attitude_input import AttitudeSpec
from ..scene.schema import Finite, NonNegative, Positive, Spec, Vec3
from ..trajectory import Trajectory
from ..yamlfile import read_mapping, validation_error


class StartSpec(Spec):
    position: Vec3 = (0.0, 0.0, 0.0)
    attitude: AttitudeSpec = AttitudeSpec.identity()
    angular_velocity: Vec3 = (0.0, 0.0, 0.0)      # body frame [rad/s]
    joints: tuple[Finite, ...] | None = None


class GoalSpec(Spec):
    position: Vec3 | None = None
    attitude: AttitudeSpec | None = None
    end_effector_target: Vec3 | None = None


class ControllerSpec(Spec):
    dt: Positive = 0.1
    horizon: int = 10
    options: dict[str, Any] = {}


class ToleranceSpec(Spec):
    attitude: Positive = 0.01
    position: Positive = 0.01
    rate: Positive = 0.005


class Manoeuvre(Spec):
    name: str
    description: str = ""
    robot: str = "astrobee_arm"
    attitude_form: Literal["euler", "so3"] = "so3"
    chart: Literal["start", "goal", "midway"] = "midway"
    start: StartSpec = StartSpec()
    goal: GoalSpec = GoalSpec()
    duration: Positive
    settle: NonNegative = 5.0
    controller: ControllerSpec = ControllerSpec()
    tolerance: ToleranceSpec = ToleranceSpec()

    # ------------------------------------------------------------------ reading
    @classmethod
    def from_dict(cls, doc: dict, source: str = "<dict>", **overrides) -> "Manoeuvre":
        try:
            return cls.model_validate({**doc, **overrides})
        except ValidationError as exc:
            raise validation_error(exc, source) from None

    @classmethod
    def load(cls, name_or_path: str | Path, **overrides) -> "Manoeuvre":
        """A YAML file or a shipped manoeuvre by name (``tumble_recovery``, ``pitch_flip``, ...);
        ``overrides``: top-level fields to replace (``attitude_form="euler"``)."""
        path = Path(name_or_path)
        if path.suffix not in (".yaml", ".yml") and not path.is_file():
            path = resources.manoeuvre_file(str(name_or_path))
            if not path.is_file():
                raise SceneError("manoeuvre", str(name_or_path), f"no {path.name} in {path.parent}")
        return cls.from_dict(read_mapping(path, "manoeuvre file", "manoeuvre", SceneError), str(path), **overrides)

    # ------------------------------------------------------------------ the problem
    def rotations(self) -> tuple[np.ndarray, np.ndarray]:
        """(R_start, R_goal), body to world."""
        R0 = self.start.attitude.rotation()
        return R0, (self.goal.attitude.rotation() if self.goal.attitude is not None else R0)

    def chart_centre(self) -> np.ndarray:
        R0, R1 = self.rotations()
        if self.chart == "start":
            return R0
        if self.chart == "goal":
            return R1
        Rs, _, _ = so3.geodesic(R0, R1, [0.5], [0.0], [0.0], hint=self._turn_hint(R0))
        return Rs[0]

    def _turn_hint(self, R0) -> np.ndarray | None:
        """The written goal rotation vector's direction in R0's body frame (which way a half turn goes)."""
        hint = self.goal.attitude.rotation_vector_hint() if self.goal.attitude is not None else None
        return None if hint is None else R0.T @ hint

    def robot_model(self) -> RobotModel:
        """The robot in this manoeuvre's attitude form (so3: chart centred as ``chart`` says)."""
        robot = RobotModel.load(self.robot, attitude=self.attitude_form)
        if self.attitude_form == "so3":
            robot.set_chart_centre(self.chart_centre())
        return robot

    def states(self, robot: RobotModel) -> tuple[np.ndarray, np.ndarray]:
        """(x0 with the start's body rate, the goal hover state)."""
        R0, R1 = self.rotations()
        joints = None if self.start.joints is None else np.asarray(self.start.joints, dtype=float)
        if joints is not None and joints.size != robot.n_joints:
            raise SceneError("start.joints", list(self.start.joints), f"expected {robot.n_joints} joint angles")
        a0 = robot.attitude_coordinates(R0)
        x0 = robot.hover_state(self.start.position, a0, joints)
        w = np.asarray(self.start.angular_velocity, dtype=float)
        x0[robot.layout.attitude_rate] = w if robot.attitude_form == "so3" else np.linalg.solve(rate_matrix(a0), w)
        # a half turn's goal coordinates: on the branch the turn reaches (start + the slerp's rotation)
        w01 = so3.log3(R0.T @ R1)
        hint = self._turn_hint(R0)
        if hint is not None and abs(np.linalg.norm(w01) - np.pi) < 1e-6 and w01 @ hint < 0:
            w01 = -w01
        near = a0 + (robot.chart_centre.T @ R0 @ w01 if robot.attitude_form == "so3" else 0.0)
        a1 = robot.attitude_coordinates(R1, near=near if robot.attitude_form == "so3" else None)
        if robot.attitude_form == "euler":
            for label, a in (("start.attitude", a0), ("goal.attitude", a1)):
                if abs(a[1]) >= 0.5 * np.pi - 1e-6:
                    raise SceneError(label, a.tolist(), "pitch +-pi/2 is the Euler form's singularity: "
                                                        "use attitude_form: so3")
        x1 = robot.hover_state(self._goal_position(robot, R1, joints), a1, joints)
        return x0, x1

    def _goal_position(self, robot, R1, joints) -> np.ndarray:
        if self.goal.end_effector_target is not None:
            rest = robot.hover_state(joints=joints)
            rest[robot.layout.attitude] = robot.attitude_coordinates(np.eye(3))
            offset = robot.end_effector_position(rest)          # body-frame offset at identity attitude
            return np.asarray(self.goal.end_effector_target) - R1 @ offset
        return np.asarray(self.goal.position if self.goal.position is not None else self.start.position, dtype=float)

    def reference(self, robot: RobotModel) -> tuple[np.ndarray, Trajectory]:
        """(x0, the timed reference): a rest-to-rest move start -> goal (a hover when they coincide)."""
        from ..control.reference import rest_to_rest_reference

        x0, x1 = self.states(robot)
        rest = x0.copy()
        rest[robot.layout.rates] = 0.0
        dt = self.controller.dt
        if np.allclose(rest, x1, atol=1e-12):
            t = np.arange(0.0, self.duration + 0.5 * dt, dt)
            ref = Trajectory(t, np.repeat(x1[None], t.size, 0), np.zeros((t.size, robot.nu)),
                             {"kind": "retimed", "source": "hover"})
        else:
            ref = rest_to_rest_reference(robot, rest, x1, self.duration, dt=dt)
        return x0, ref

    # ------------------------------------------------------------------ flying
    def fly(self, controller: str, robot: RobotModel | None = None, **settings):
        """Fly with controller ``controller`` (a registered name): (SimulationLog, report dict with
        the final attitude/position/rate errors, whether they are within ``tolerance``, solve times)."""
        from ..control import make_controller
        from ..control.simulator import simulate

        robot = robot if robot is not None else self.robot_model()
        x0, ref = self.reference(robot)
        opts = {"dt": self.controller.dt, "horizon": self.controller.horizon, **self.controller.options, **settings}
        if controller == "lqr":
            opts.pop("horizon")
        ctrl = make_controller(controller, robot, **opts)
        start = time.perf_counter()
        log = simulate(robot, ctrl, ref, x0=x0, duration=self.duration + self.settle)
        return log, self.report(robot, log, ref, controller, time.perf_counter() - start)

    def report(self, robot: RobotModel, log, ref: Trajectory, controller: str, wall: float) -> dict:
        lay = robot.layout
        x_end, x_goal = log.x[-1], ref.x[-1]
        att = float(np.linalg.norm(so3.log3(robot.rotation(x_goal).T @ robot.rotation(x_end))))
        pos = float(np.linalg.norm(x_end[lay.position] - x_goal[lay.position]))
        omega = x_end[lay.attitude_rate] if robot.attitude_form == "so3" else \
            rate_matrix(x_end[lay.attitude]) @ x_end[lay.attitude_rate]
        rate = float(np.linalg.norm(omega))
        tol = self.tolerance
        return {"manoeuvre": self.name, "attitude_form": robot.attitude_form, "controller": controller,
                "final_attitude_error_rad": att, "final_position_error_m": pos, "final_body_rate_rad_s": rate,
                "done": bool(att <= tol.attitude and pos <= tol.position and rate <= tol.rate),
                "steps": int(log.steps), "status_counts": log.summary()["status_counts"],
                "solve_time_median_ms": float(np.median(log.solve_time) * 1e3), "wall_s": float(wall)}
