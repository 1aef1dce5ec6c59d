"""OMPL-style problem set-up: space, SpaceInformation (validity checker + motion validator), start,
goal region and ``og.SimpleSetup``, then ``solve(planner=<registry name>, time=..., iterations=...)``.

    problem = PlanningProblem.from_scene(Scene.load("printer_to_site"), robot, planned="base")
    result = problem.solve("lqr_rrtstar", time=2.0)
    result.exact, result.cost, result.trajectory      # Trajectory kind "planned" for LQR-RRT*
    result = problem.solve("lqr_rrtstar", iterations=500, time=30.0)   # reproducible on any load

A problem may start from any state (velocity and rates too: a robot in flight) at any start time
``start_time`` (the checker's clock: moving keep-outs are where their schedules put them then, and
LQR-RRT*'s tree arrives at its nodes from then on, docs/planning.md "Time-aware planning").

Budgets: ``time`` alone is wall-clock (what a planner finds then depends on the machine's load);
``iterations`` is a count of termination-condition evaluations, which LQR-RRT* and OMPL's stock
planners make once per planner iteration (:class:`IterationBudget`), so the same seed gives the
same tree on any load. With both, whichever ends first stops the planner and
:attr:`PlanResult.stopped_by` says which ("iterations", or "planner" when it ended by itself, e.g.
RRTConnect at its first solution: reproducible; "time": the wall-clock cap bound, the result
depends on timing).
"""
from __future__ import annotations

import time as _time
from dataclasses import dataclass, field

import numpy as np
from ompl import base as ob

from ..validation import as_array
from ..errors import InputError
from ..trajectory import Trajectory
from . import registry
from .objective import path_cost
from .planner import LQRRRTstar
from .space import LQRSpace
from .validity import PositionChecker, install


class LQRGoalRegion(ob.GoalSampleableRegion):
    """The goal state with a tolerance: ``metric="euclidean"`` (norm over the planned states) or
    ``"lqr"`` (sqrt of the LQR cost-to-go to the goal). ``distances`` is the vectorised form the
    planner uses; OMPL calls distanceGoal / sampleGoal."""

    def __init__(self, si, space: LQRSpace, target, tolerance: float, metric: str = "euclidean"):
        super().__init__(si)
        if metric not in ("euclidean", "lqr"):
            raise InputError("goal_metric", metric, "must be 'euclidean' or 'lqr'")
        if not (np.isfinite(tolerance) and tolerance > 0):
            raise InputError("goal_tolerance", tolerance, "must be positive")
        self.space, self.metric = space, metric
        self.target = as_array(target, "goal", (space.nx,))
        self.setThreshold(float(tolerance))

    def distances(self, X) -> tuple[np.ndarray, np.ndarray]:
        X = np.atleast_2d(X)
        if self.metric == "lqr":
            d = np.sqrt(np.maximum(self.space.cost_to_go(X, self.target), 0.0))
        else:
            d = np.linalg.norm(X - self.target, axis=1)
        return d <= self.getThreshold(), d

    def distanceGoal(self, state) -> float:
        return float(self.distances(self.space.to_numpy(state)[None])[1][0])

    def sampleGoal(self, state) -> None:
        self.space.set_state(state, self.target)

    def maxSampleCount(self) -> int:
        return 1


@dataclass
class PlanResult:
    """What one solve gives: OMPL status, the path (planned states (n, d)), its LQR cost (same
    evaluation for every planner), planning time, tree size, and for LQR-RRT* the dynamically
    feasible trajectory (kind "planned")."""

    planner: str
    status: str
    exact: bool
    states: np.ndarray | None
    cost: float
    planning_time: float
    tree_size: int
    trajectory: Trajectory | None = None
    progress: dict = field(default_factory=dict)
    iterations: int = 0                # termination-condition evaluations (~ planner iterations)
    stopped_by: str = "time"           # "iterations" | "planner" (it ended itself) | "time" (the clock bound)

    @property
    def reproducible(self) -> bool:
        """True when a deterministic budget (not the clock) ended the solve."""
        return self.stopped_by != "time"

    @property
    def solved(self) -> bool:
        return self.states is not None


class PlanningProblem:
    """An LQRSpace + checker + start/goal wired into ``og.SimpleSetup`` (``self.ss``). The start
    may move (any state inside the bounds); it is at the start at ``checker.start_time``."""

    def __init__(self, space: LQRSpace, checker: PositionChecker, start, goal, goal_tolerance: float = 0.05,
                 goal_metric: str = "euclidean"):
        from ompl import geometric as og

        self.space, self.checker = space, checker
        self.start = as_array(start, "start", (space.nx,))
        self.goal = as_array(goal, "goal", (space.nx,))
        for label, x in (("start", self.start), ("goal", self.goal)):
            if not self._free_there(label, x):
                when = f"at t = {self.start_time:g} s" if label == "start" else "after the keep-outs' schedules end"
                raise InputError(label, x[checker.position_indices].tolist(),
                                 f"position is in collision {when} or outside the workspace")
            if not space.in_bounds(x)[0]:
                raise InputError(label, x.tolist(), "outside the planning bounds")
        self.ss = og.SimpleSetup(space.ompl_space())
        self.si = self.ss.getSpaceInformation()
        self._validity = install(self.si, space, checker)
        st = space.ompl_space().allocState()
        space.set_state(st, self.start)
        self._start_state = st
        self.ss.setStartState(st)
        self.full_start = space.embed(self.start)   # the robot's whole state at the start (re-timing starts there)
        self.goal_region = LQRGoalRegion(self.si, space, self.goal, goal_tolerance, goal_metric)
        self.ss.setGoal(self.goal_region)

    @property
    def start_time(self) -> float:
        """The time [s] the robot is at ``start`` (the checker's clock)."""
        return self.checker.start_time

    def _free_there(self, label: str, x) -> bool:
        """The start is free at the start time; the goal (static keep-outs: free; moving ones:) free
        for good once every schedule has ended, else no plan could hold there."""
        if label == "start" or self.checker.snapshot is None:
            return bool(self.checker.states_free(x[None])[0])
        from .timing import TimedChecker

        timed = TimedChecker(self.checker, self.space.dt)
        end = max(self.start_time, timed.moving.end_time())
        return bool(timed.static.states_free(x[None])[0] and timed.hold_free(x[None], end)[0])

    # ------------------------------------------------------------------ from a scene
    @classmethod
    def from_scene(cls, scene, robot=None, planned: str = "base", goal_tolerance: float | None = None,
                   goal_metric: str = "euclidean", *, start=None, start_time: float = 0.0,
                   **space_settings) -> "PlanningProblem":
        """The scene's bounds, keep-outs, start and goal for ``robot`` (default: the scene's);
        ``start``: instead of the scene's start, a robot state in flight — a full robot state
        (``robot.nx``), a planned base state (12: position, attitude, velocity, rates; the arm at the
        scene's start joints) or a scene ``Pose``; ``start_time``: when the robot is there [s]
        (moving keep-outs are where their schedules put them then); ``space_settings``: the
        LQRSpace's (dt, steer_steps, Q, R, ...; defaults in :data:`~.parameters.PARAMETERS`).
        A so3 robot (the default for a scene with ``attitude_form: so3``) gets its chart re-centred
        half-way between the scene's start and goal attitudes (a full ``start`` state is read in
        that chart)."""
        from ..model import RobotModel

        robot = RobotModel.load(scene.robot, attitude=scene.attitude_form) if robot is None else robot
        if scene.attitude_form == "so3" and robot.attitude_form == "euler":
            raise InputError("robot", robot.name, "the scene is attitude_form: so3 (any pitch): load the robot "
                             "with RobotModel.load(name, attitude='so3')")
        lay = robot.layout
        if robot.attitude_form == "so3":
            return cls._from_scene_so3(scene, robot, planned, goal_tolerance, goal_metric, start, start_time,
                                       **space_settings)
        x_start, x_goal = start_state(scene.start.state(lay), start, lay), scene.goal.state(lay)
        return cls._from_states(scene, robot, x_start, x_goal, _box_from(scene, x_start, lay), planned, goal_tolerance,
                                goal_metric, start_time, **space_settings)

    @classmethod
    def _from_scene_so3(cls, scene, robot, planned, goal_tolerance, goal_metric, start, start_time,
                        **space_settings) -> "PlanningProblem":
        """A so3 robot: the chart is re-centred half-way between the scene's start and goal
        attitudes (on the robot: the controllers that fly the plan share it), the scene's Euler
        start/goal converted, the attitude bounded by |phi_i| <= pi in that chart."""
        from ..model import so3
        from ..model.rotations import rotation

        lay = robot.layout
        R0, R1 = rotation(np.array(scene.start.attitude)), rotation(np.array(scene.goal.attitude))
        robot.set_chart_centre(so3.geodesic(R0, R1, [0.5], [0.0], [0.0])[0][0])
        x_start = robot.state_from_euler(scene.start.state(lay), "start")
        if start is not None:
            x_start = start_state(x_start, start, lay)
        x_goal = robot.state_from_euler(scene.goal.state(lay), "goal")
        low, high = _box_from(scene, x_start, lay)
        low[3:6], high[3:6] = -np.pi, np.pi
        return cls._from_states(scene, robot, x_start, x_goal, (low, high), planned, goal_tolerance, goal_metric,
                                start_time, **space_settings)

    @classmethod
    def _from_states(cls, scene, robot, x_start, x_goal, box, planned, goal_tolerance, goal_metric, start_time,
                     **space_settings) -> "PlanningProblem":
        lay = robot.layout
        low, high = box
        if planned == "all":
            full_low, full_high = np.empty(lay.nx), np.empty(lay.nx)
            full_low[lay.base_states], full_high[lay.base_states] = low, high
            full_low[lay.joints], full_high[lay.joints] = -np.pi, np.pi
            full_low[lay.joint_rates], full_high[lay.joint_rates] = -0.5, 0.5
            low, high = full_low, full_high
        elif planned != "base":
            raise InputError("planned", planned, "must be 'base' or 'all'")
        held = x_start.copy()
        if planned == "base":
            held[lay.joint_rates] = 0.0      # the locked arm is held still
        space = LQRSpace(robot, planned=planned, bounds=(low, high), x_fixed=held, **space_settings)
        pos = scene.bounds.position
        checker = PositionChecker(scene.keepouts, position_indices=(0, 1, 2),
                                  workspace=(np.asarray(pos.low), np.asarray(pos.high)), start_time=start_time)
        tol = goal_tolerance if goal_tolerance is not None else (scene.goal.tolerance or 0.05)
        problem = cls(space, checker, space.project(x_start), space.project(x_goal), tol, goal_metric)
        problem.full_start = x_start.copy()
        return problem

    # ------------------------------------------------------------------ solving
    def make_planner(self, name: str = "lqr_rrtstar", **params):
        return registry.make_planner(name, self.si, self.space, self.checker, **params)

    def solve(self, planner: str = "lqr_rrtstar", time: float = 5.0, iterations: int | None = None,
              **params) -> PlanResult:
        """Solve with a registry configuration (``registry.list_planners()``) for ``iterations``
        planner iterations (None: no count) and at most ``time`` seconds (see the module doc)."""
        time = _positive_seconds(time)
        cfg = registry.load_config(planner)
        self.ss.clear()
        self.ss.setOptimizationObjective(registry.make_objective(cfg, self.si, self.space))
        p = self.make_planner(planner, **params)
        self.ss.setPlanner(p)
        budget = IterationBudget(iterations)
        t0 = _time.perf_counter()
        status = self.ss.solve(budget.condition(time))
        elapsed = _time.perf_counter() - t0
        text = str(status)
        exact = text == "Exact solution"
        states, traj = None, None
        if self.ss.haveSolutionPath():
            path = self.ss.getSolutionPath()
            states = np.array([self.space.to_numpy(path.getState(i)) for i in range(path.getStateCount())])
        ours = isinstance(p, LQRRRTstar)
        if ours and p.best_node >= 0:
            traj = p.solution_trajectory()
            traj.meta["status"] = text
        cost = path_cost(self.space, states) if states is not None else float("inf")
        tree = p.n if ours else _ompl_tree_size(p)
        progress = p.progress() if ours else {}
        stopped_by = "iterations" if budget.spent else ("time" if elapsed >= time else "planner")
        return PlanResult(cfg.name, text, exact, states, cost, elapsed, tree, traj, progress, budget.count, stopped_by)


class IterationBudget:
    """A counting termination condition: true from its ``limit``-th evaluation on (None: never).
    LQR-RRT* evaluates the condition once per iteration (``while not ptc(): iterate()``), so do
    OMPL's tree planners in their main loop: the count is a deterministic iteration budget.
    :meth:`condition` ORs it with a wall-clock cap (OMPL's timed condition, evaluated inline)."""

    def __init__(self, limit: int | None):
        if limit is not None and not _whole_positive(limit):
            raise InputError("iterations", limit, "must be a whole number of planner iterations >= 1, or None")
        self.limit = None if limit is None else int(limit)
        self.count = 0

    @property
    def spent(self) -> bool:
        return self.limit is not None and self.count >= self.limit

    def __call__(self) -> bool:
        if self.spent:
            return True
        self.count += 1
        return False

    def condition(self, seconds: float) -> ob.PlannerTerminationCondition:
        """This budget OR ``seconds`` of wall clock. The count runs without a limit too (it is
        :attr:`PlanResult.iterations`). No period argument: evaluated on the planner's own thread,
        at every call (deterministic)."""
        timed = ob.timedPlannerTerminationCondition(float(seconds))
        return ob.plannerOrTerminationCondition(ob.PlannerTerminationCondition(self), timed)


def _whole_positive(value) -> bool:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        return False
    return bool(np.isfinite(value) and value >= 1 and int(value) == value)


def _positive_seconds(value) -> float:
    try:
        seconds = float(value)
    except (TypeError, ValueError):
        raise InputError("time", value, "must be a number of seconds") from None
    if not (np.isfinite(seconds) and seconds > 0):
        raise InputError("time", value, "must be a finite number of seconds > 0")
    return seconds


def _box_from(scene, x_start, layout) -> tuple[np.ndarray, np.ndarray]:
    """The scene's base-state box, its velocity and rate bounds raised to cover a faster start
    (:meth:`~ompl_lqr.scene.Bounds.covering`): a plan starts where the robot is."""
    bounds = scene.bounds.covering(x_start[layout.linear_velocity], x_start[layout.attitude_rate])
    return bounds.base_box()


def start_state(scene_start: np.ndarray, start, layout) -> np.ndarray:
    """The full robot state to start from: the scene's (``start`` None), a full state, a base state
    (12, the arm held at the scene start's joints) or anything with ``state(layout)`` (a Pose)."""
    if start is None:
        return scene_start
    if hasattr(start, "state"):
        return start.state(layout)
    x = as_array(start, "start")
    if x.shape == (layout.nx,):
        return x.copy()
    base = np.asarray(layout.base_states)
    if x.shape == (base.size,):
        full = scene_start.copy()
        full[base] = x
        return full
    raise InputError("start", x.shape, f"expected a full robot state ({layout.nx}) or a base state ({base.size})")


def _ompl_tree_size(planner) -> int:
    pd = ob.PlannerData(planner.getSpaceInformation())
    planner.getPlannerData(pd)
    return int(pd.numVertices())
