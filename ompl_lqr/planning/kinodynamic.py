"""The same planning problem for OMPL's kinodynamic (control-space) planners: ``oc.RRT``, ``oc.EST``,
``oc.KPIECE1``.

    kino = KinodynamicProblem(problem)              # problem: a PlanningProblem
    result = kino.solve("oc_rrt", time=10.0)        # registry names (planners/oc_*.yaml)
    result.states, result.controls, result.trajectory

What is shared with the geometric problem: the planned state space and its bounds (the
``LQRSpace``'s owned OMPL space), the validity checker (the same :class:`PositionChecker` on the
base position), the start and the goal region (:class:`LQRGoalRegion`, same tolerance and
metric). Propagated states must also lie inside the state space's bounds (Astrobee's nominal
flight mode: |v| <= 0.2 m/s, |Euler rates| <= 10 deg/s per axis), which sampled geometric states
satisfy by construction: without this, random torques (0.5 N m) spin the base within a few steps
and the trees never come near the goal (measured: 0 of 9 exact on a 0.3 m problem).

What is new: controls are the planned inputs bounded by the actuator limits (``space.u_low`` / ``u_high``), and the state propagator is the planner's model,
``space.dynamics`` (for a robot base: the batched locked-arm rigid body), one RK4 step of the
propagation step size ``dt`` (default: the space's ``dt``) per call. OMPL's control planners pick
a random control held for ``min_steps..max_steps`` steps (a Python ``StatePropagator`` cannot be
subclassed in OMPL 2.0.1, so it is given as a callable; ``oc.SST``/``oc.PDST`` cannot be
constructed: docs/planning.md).

A solution ``oc.PathControl`` becomes dense arrays (:func:`path_arrays`): the states after every
propagation step and the control of each step, hence a time-parameterised trajectory (kind
"planned", step ``dt``) for post-processing, like LQR-RRT*'s.
"""
from __future__ import annotations

import time as _time
from dataclasses import dataclass, field

import numpy as np
from ompl import base as ob
from ompl import control as oc

from ..errors import InputError
from ..model.discretize import rk4_step
from ..trajectory import Trajectory
from . import registry
from .objective import path_cost
from .problem import LQRGoalRegion
from .validity import ValidityChecker


class BoundedValidityChecker(ValidityChecker):
    """The geometric problem's validity (base position free and inside the workspace) and the state
    inside the state space's bounds (velocities, rates, attitude), which propagation can leave."""

    def isValid(self, state) -> bool:
        x = self.space.to_numpy(state)[None]
        return bool(self.space.in_bounds(x)[0] and self.checker.states_free(x)[0])


@dataclass
class KinodynamicResult:
    """One control-space solve: OMPL status, the dense states (n+1, d) and controls (n, nu) at
    step ``dt``, their time-parameterised trajectory and the LQR path cost of the states."""

    planner: str
    status: str
    exact: bool
    states: np.ndarray | None
    controls: np.ndarray | None
    dt: float
    cost: float
    planning_time: float
    trajectory: Trajectory | None = None
    progress: dict = field(default_factory=dict)

    @property
    def solved(self) -> bool:
        return self.states is not None


class KinodynamicProblem:
    """A :class:`~.problem.PlanningProblem` as an ``oc.SimpleSetup`` (``self.ss``; module doc).

    ``dt``: propagation step [s] (default: the space's ``dt``); ``min_steps`` / ``max_steps``: how
    many steps a sampled control is held (OMPL's ``setMinMaxControlDuration``)."""

    def __init__(self, problem, dt: float | None = None, min_steps: int = 1, max_steps: int = 15):
        space = problem.space
        self.problem, self.space = problem, space
        self.dt = float(space.dt if dt is None else dt)
        if not (np.isfinite(self.dt) and self.dt > 0):
            raise InputError("dt", dt, "must be a positive step in seconds")
        if not (isinstance(min_steps, int) and isinstance(max_steps, int) and 1 <= min_steps <= max_steps):
            raise InputError("max_steps", (min_steps, max_steps), "need integers 1 <= min_steps <= max_steps")
        if not (np.all(np.isfinite(space.u_low)) and np.all(np.isfinite(space.u_high))):
            raise InputError("u_limits", (space.u_low.tolist(), space.u_high.tolist()),
                             "control planners need finite actuator limits (the control bounds)")
        self.control_space = oc.RealVectorControlSpace(space.ompl_space(), space.nu)
        bounds = ob.RealVectorBounds(space.nu)
        for i in range(space.nu):
            bounds.setLow(i, float(space.u_low[i]))
            bounds.setHigh(i, float(space.u_high[i]))
        self.control_space.setBounds(bounds)
        self.ss = oc.SimpleSetup(self.control_space)
        self.si = self.ss.getSpaceInformation()
        self._validity = BoundedValidityChecker(self.si, space, problem.checker)
        self.ss.setStateValidityChecker(self._validity)
        self.ss.setStatePropagator(self.propagate)
        self.si.setPropagationStepSize(self.dt)
        self.si.setMinMaxControlDuration(int(min_steps), int(max_steps))
        self.min_steps, self.max_steps = int(min_steps), int(max_steps)
        self.propagations = 0
        st = space.ompl_space().allocState()
        space.set_state(st, problem.start)
        self._start_state = st
        self.ss.setStartState(st)
        g = problem.goal_region
        self.goal_region = LQRGoalRegion(self.si, space, g.target, g.getThreshold(), g.metric)
        self.ss.setGoal(self.goal_region)

    @property
    def checker(self):
        return self.problem.checker

    @property
    def start(self) -> np.ndarray:
        return self.problem.start

    # ------------------------------------------------------------------ the model
    def step(self, x: np.ndarray, u: np.ndarray, duration: float) -> np.ndarray:
        """One RK4 step of ``space.dynamics`` of length ``duration`` from planned state ``x``."""
        return rk4_step(self.space.dynamics.f_batch, np.asarray(x, float)[None], np.asarray(u, float)[None],
                        float(duration))[0]

    def propagate(self, start, control, duration, result) -> None:
        """OMPL's state propagator (called by C++ once per propagation step)."""
        self.propagations += 1
        u = np.fromiter((control[i] for i in range(self.space.nu)), float, self.space.nu)
        self.space.set_state(result, self.step(self.space.to_numpy(start), u, duration))

    # ------------------------------------------------------------------ solving
    def make_planner(self, name: str = "oc_rrt", **params):
        cfg = registry.load_config(name)
        if not cfg.is_control:
            raise InputError("planner", name, f"{cfg.planner} is not a control planner (oc.<class>)")
        return registry.make_planner(name, self.si, self.space, **params)

    def solve(self, planner: str = "oc_rrt", time: float = 5.0, **params) -> KinodynamicResult:
        """Solve with a control-planner configuration for ``time`` seconds."""
        cfg = registry.load_config(planner)
        self.ss.clear()
        p = self.make_planner(planner, **params)
        self.ss.setPlanner(p)
        t0 = _time.perf_counter()
        status = str(self.ss.solve(float(time)))
        elapsed = _time.perf_counter() - t0
        states = controls = traj = None
        if self.ss.haveSolutionPath():
            states, controls = path_arrays(self.space, self.ss.getSolutionPath(), self.dt)
            traj = self.trajectory(states, controls, planner=cfg.name, status=status)
        cost = path_cost(self.space, states) if states is not None else float("inf")
        return KinodynamicResult(cfg.name, status, status == "Exact solution", states, controls, self.dt, cost,
                                 elapsed, traj, {"propagations": self.propagations})

    def trajectory(self, states, controls, **meta) -> Trajectory:
        """Dense states and per-step controls -> a full-state Trajectory (kind "planned", step dt)."""
        return self.space.replace(dt=self.dt).to_trajectory(states, controls, meta)


def path_arrays(space, path, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """An ``oc.PathControl`` -> (states (n+1, d) after every propagation step, controls (n, nu)).

    The path holds the states at control switches and each control's duration (a multiple of
    ``dt``); the intermediate states are those OMPL's own propagation gives (``interpolate()`` on
    a copy), so they are exactly what the planner checked."""
    controls = []
    for i in range(path.getControlCount()):
        steps = int(round(path.getControlDuration(i) / dt))
        c = path.getControl(i)
        u = np.fromiter((c[j] for j in range(space.nu)), float, space.nu)
        controls.extend([u] * steps)
    dense = oc.PathControl(path)
    dense.interpolate()
    states = np.array([space.to_numpy(dense.getState(i)) for i in range(dense.getStateCount())])
    U = np.array(controls).reshape(-1, space.nu)
    if len(states) != len(U) + 1:
        raise InputError("path", (len(states), len(U)), "interpolated states do not match the control steps")
    return states, U
