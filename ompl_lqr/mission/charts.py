"""An ``attitude_form: so3`` mission's attitude charts (docs/model.md, "Attitude: Euler or SO(3)").

The so3 robot's state carries its attitude as a rotation vector phi about a chart centre C
(R = C exp(phi)). Between legs the mission keeps its states in the *mission chart*, C = I (phi is
then the world rotation vector: :meth:`Scenario.tasks` runs in it); each leg flies in its own chart,
centred half-way between the leg's start and goal attitudes (as
:meth:`PlanningProblem.from_scene <ompl_lqr.planning.problem.PlanningProblem.from_scene>` centres a
scene's), so a leg from level flight to the arm pointing straight up spans abs(phi) <= pi / 4.
:meth:`LegCharts.enter` re-centres the robot (and a separate plant: a model mismatch) and converts
the leg's start and goal; :meth:`LegCharts.leave` brings the final state back. Every flown
trajectory records its leg's chart (``meta["chart_centre"]``), so a resumed mission re-enters it
(:meth:`LegCharts.use`). The controllers read the chart from the robot when a leg's flight starts
(the NMPC's compiled model takes it as a parameter; a controller with a chart built in refuses a
stale one: :class:`~ompl_lqr.control.nmpc.NonlinearMPC`).

An Euler mission passes through unchanged (the paper's form: every method is the identity).
"""
from __future__ import annotations

import numpy as np

from ..errors import SceneError
from ..model import so3


class LegCharts:
    """The chart of each leg of a mission flown by ``robot`` (and ``plant``, if another model)."""

    def __init__(self, robot, plant=None):
        self.models = [robot] + ([plant] if plant is not None and plant is not robot else [])
        self.active = robot.attitude_form == "so3"
        self.robot = robot
        if self.active:
            self._set(np.eye(3))

    @property
    def centre(self) -> np.ndarray:
        return self.robot.chart_centre.copy() if self.active else np.eye(3)

    def enter(self, x: np.ndarray, goal: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Re-centre the chart half-way between ``x``'s and ``goal``'s attitudes (both in the mission
        chart); returns both in the leg's chart."""
        if not self.active:
            return x, goal
        R0, R1 = self._world(x), self._world(goal)
        self._set(so3.geodesic(R0, R1, [0.5], [0.0], [0.0])[0][0])
        return self._in_chart(x, R0), self._in_chart(goal, R1)

    def in_leg(self, state: np.ndarray) -> np.ndarray:
        """A state of the mission chart in the current leg's chart."""
        return self._in_chart(state, self._world(state)) if self.active else state

    def start(self, x: np.ndarray) -> dict:
        """The planner's keyword for the leg's start: so3, the state itself (``start=``: the scene
        file holds the attitude rates at rest); Euler, none (the scene's start is the state)."""
        return {"start": x} if self.active else {}

    def leave(self, x: np.ndarray) -> np.ndarray:
        """A state of the current leg's chart in the mission chart."""
        if not self.active:
            return x
        out = np.array(x, dtype=float)
        out[self.robot.layout.attitude] = so3.log3(self.robot.rotation(x))
        return out

    def in_mission(self, trajectory):
        """A flown trajectory of the current leg with its states in the mission chart (the rotation
        vector kept continuous: each sample on the branch nearest the one before), for the
        mission-wide timeline the report, Fig. 8 and the replay draw with the robot back in the
        mission chart (:meth:`reset`); Euler: the trajectory itself."""
        if not self.active:
            return trajectory
        att, xs = self.robot.layout.attitude, np.array(trajectory.x, dtype=float)
        for k, x in enumerate(trajectory.x):
            phi = so3.log3(self.robot.rotation(x))
            xs[k, att] = phi if k == 0 else so3.nearest_rotation_vector(phi, xs[k - 1, att])
        return type(trajectory)(trajectory.t.copy(), xs, trajectory.u.copy(),
                                {**trajectory.meta, "chart_centre": np.eye(3).tolist()})

    def reset(self) -> None:
        """Back to the mission chart (C = I)."""
        if self.active:
            self._set(np.eye(3))

    def use(self, trajectory) -> None:
        """Re-enter the chart a flown trajectory was flown in (a resumed mission's kept legs)."""
        if self.active:
            centre = trajectory.meta.get("chart_centre")
            self._set(np.eye(3) if centre is None else np.asarray(centre, dtype=float))

    def stamp(self, trajectory) -> None:
        """Record the current chart on a trajectory (or simulation log) of this leg (``meta["chart_centre"]``)."""
        if self.active and getattr(trajectory, "meta", None) is not None:
            trajectory.meta.update(attitude_form="so3", chart_centre=self.robot.chart_centre.tolist())

    def scene_pose(self, x: np.ndarray) -> dict:
        """A state as a scene file's pose: Euler, as it is; so3, the attitude as the world rotation
        vector and the rates at rest (a scene's rates are Euler rates, singular at pitch = +-pi/2;
        the planner starts from the mission's state itself, ``plan_leg(start=...)``)."""
        lay = self.robot.layout
        pose = {"position": x[lay.position].tolist(), "attitude": x[lay.attitude].tolist(),
                "velocity": x[lay.linear_velocity].tolist(), "attitude_rate": x[lay.attitude_rate].tolist(),
                "joints": x[lay.joints].tolist()}
        if self.active:
            pose["attitude"] = {"rotation_vector": so3.log3(self.robot.rotation(x)).tolist()}
            pose["attitude_rate"] = [0.0, 0.0, 0.0]
        return pose

    def _world(self, x: np.ndarray) -> np.ndarray:
        return so3.exp3(np.asarray(x, dtype=float)[self.robot.layout.attitude])     # the mission chart: C = I

    def _in_chart(self, x: np.ndarray, R: np.ndarray) -> np.ndarray:
        out = np.array(x, dtype=float)
        out[self.robot.layout.attitude] = self.robot.attitude_coordinates(R)
        return out

    def _set(self, centre: np.ndarray) -> None:
        for model in self.models:
            model.set_chart_centre(centre)


def check_attitude_form(scenario) -> None:
    """SceneError for what an so3 mission does not fly: in-flight replanning (a replan would
    re-centre the chart in the middle of a leg)."""
    if scenario.attitude_form == "so3" and scenario.events:
        raise SceneError("events", f"{len(scenario.events)} event(s)",
                         "scenario events (in-flight replanning) are flown in the Euler form only: "
                         "use attitude_form: euler, or leave events out")
