"""LQR-RRT* (the paper's seven components) as an OMPL planner written in Python.

Each component is its own method: :meth:`LQRRRTstar.sample` (random sampling with goal bias),
:meth:`nearest` (argmin of the LQR cost-to-go about the sample), :meth:`extend` (LQR steer,
truncated at the step budget and at the first collision), :meth:`near` (the nodes within
gamma (log n / n)^(1/n_x) in the LQR metric, or the k nearest), :meth:`choose_parent` (lowest
cost-to-come through an LQR steering that reaches the new node), :meth:`collision_free` (every
steered trajectory, at a resolution finer than the smallest keep-out) and :meth:`rewire`.

The tree (:mod:`.tree`) lives in preallocated numpy arrays grown by doubling; nearest/near are one
vectorised expression over all nodes, and all candidate parents (and all rewiring candidates) are
steered in one vectorised rollout (:mod:`.rewiring`). The parameters are the ``planner`` rows of
:data:`~.parameters.PARAMETERS` (validated attributes); the solution, its nonlinear flight and the
OMPL views of the tree are built by :mod:`.solution`. Every node carries its arrival time (the
checker's start time at the root, k dt per edge of k steps); among moving keep-outs every edge,
rewire (its whole subtree moves in time), goal hold and nonlinear flight is checked at the times the
robot is there (:mod:`.timing`); static scenes keep the time-free checks unchanged.

OMPL 2.0.1 limits (docs/planning.md): ``params()``/progress properties cannot be declared from
Python, so the parameters are :meth:`parameters`, progress is :meth:`progress`; the tree is
:meth:`tree` / :meth:`fill_planner_data` (``getPlannerData`` must not be overridden).
"""
from __future__ import annotations

import math
import time

import numpy as np
from ompl import base as ob

from ..errors import OmplLqrError
from ..trajectory import Trajectory
from . import guide, parameters, rewiring, solution, steering
from .goal import GoalTarget
from .sampling import Turn
from .space import LQRSpace
from .timing import TimedChecker
from .tree import Tree
from .validity import PositionChecker


@parameters.declare
class LQRRRTstar(ob.Planner):
    """LQR-RRT* on an :class:`LQRSpace`, collision checks by a :class:`PositionChecker`.

    ``params``: the planner rows of :data:`~.parameters.PARAMETERS` (``goal_bias``, ``gamma``, ...,
    docs/planning.md lists them); each is a validated attribute (a bad value is an InputError
    naming it), the ones not given keep the table's defaults.
    """

    def __init__(self, si, space: LQRSpace, checker: PositionChecker, *, name: str = "LQRRRTstar", **params):
        super().__init__(si, name)
        self.space, self.checker = space, checker
        given = parameters.check("planner", params, "an LQR-RRT* parameter")
        for key, value in {**parameters.defaults("planner"), **given}.items():
            setattr(self, key, value)
        self.goal_steps_factor = 3
        self._reset()

    # ------------------------------------------------------------------ parameters
    def _parameter_set(self, name: str) -> None:
        """Hook of the declared parameters: a new seed restarts the sampler at once (OMPL's
        Benchmark sets it in its pre-run event, after clear())."""
        if name == "seed":
            self.rng = np.random.default_rng(self.seed)

    def parameters(self) -> dict:
        """Every tunable of :data:`~.parameters.PARAMETERS`: the planner's and its space's
        (:meth:`LQRSpace.settings`) — OMPL's params() stand-in."""
        return {**{key: getattr(self, key) for key in parameters.names("planner")}, **self.space.settings()}

    def progress(self) -> dict:
        """OMPL's progress properties stand-in: iterations, nodes, best cost, solutions, timings."""
        return {"iterations": self.iterations, "nodes": self.n, "best_cost": self.best_cost,
                "solutions": self.solutions_found, "first_solution_time": self.first_solution_time,
                "rewires": self.rewires, "linearizations": self.space.linearizations,
                "goal_connections": self.goal_connections,
                "rejected_solutions": self.rejected_solutions, "nonlinear_check": self.nonlinear_check}

    # ------------------------------------------------------------------ tree
    def _reset(self) -> None:
        # nodes carry arrival times from the checker's start time; moving keep-outs are checked at
        # those times (.timing), static scenes keep the time-free checks (no TimedChecker at all)
        self.nodes = Tree(self.space.nx, self.space.nu, dt=self.space.dt, t0=getattr(self.checker, "start_time", 0.0))
        self._timed = TimedChecker.for_checker(self.checker, self.space.dt) if isinstance(self.checker, PositionChecker) else None
        self.iterations = self.rewires = self.solutions_found = self.goal_connections = self.rejected_solutions = 0
        self.nonlinear_check = None
        self._last_V = None
        self._box = (self.space.low, self.space.high)
        self.best_cost = math.inf
        self.best_node = -1
        self.first_solution_time = None
        self._keep_states: list = []   # OMPL states referenced by reported paths / planner data
        self._goal_x = None
        self._about = None             # the fixed-time steers' cost reference (the goal state)
        self._turn = None              # a sampling.Turn when the start and goal attitudes differ
        self._goal_rest = False        # the goal is a rest target of the linear steer (connect_to_goal's bound)
        self._guide = None             # a guide.Guide (corridor guidance) once searched
        self._guide_searched = False
        self.rng = np.random.default_rng(self.seed)

    def clear(self) -> None:
        """Forget the tree and restart the sampler from ``seed`` (SimpleSetup.clear, Benchmark)."""
        super().clear()
        self._reset()

    @property
    def n(self) -> int:
        """Number of tree nodes."""
        return self.nodes.n

    @property
    def X(self) -> np.ndarray:
        """Node states (capacity, d); rows ``[:n]`` are the tree's."""
        return self.nodes.X

    @property
    def edges(self) -> list:
        """Per node: (states (k+1, d), controls (k, nu)) of the edge from its parent."""
        return self.nodes.edges

    def tree(self) -> dict:
        """The tree as arrays: states (n, d), parent (n,) (-1 at the root), cost (n,), at_goal (n,)."""
        return self.nodes.arrays()

    # ------------------------------------------------------------------ the seven components
    def sample(self) -> np.ndarray:
        """Random sampling: the goal with probability goal_bias, else uniform in the sampling box
        (the bounds, attitude within ``attitude_band`` of the start/goal attitudes)."""
        if self._goal_x is not None and self.rng.random() < self.goal_bias:
            return self._goal_x.copy()
        x = self.rng.uniform(*self._box)
        idx = self.space.attitude_indices
        if self._guide is not None and self.rng.random() < self.corridor_bias:   # near the corridor (.guide)
            self._guide.place(x, self.rng, self.attitude_band, self._box[0][idx], self._box[1][idx])
        elif self._turn is not None and self.rng.random() < self.interpolated_attitude:
            x[idx] = self._turn.attitude(x, self.checker.position_indices, self.attitude_band, self.rng,
                                         self.space.low[idx], self.space.high[idx])
        if not self.sample_rates:  # rest targets: equilibria, so an LQR steer can reach them
            x[self.space.rate_indices] = 0.0
        return x

    def nearest(self, x_rand, local) -> int:
        """argmin over all nodes of the LQR cost-to-go to x_rand (one vectorised evaluation)."""
        V = self.metric_to_all(x_rand, local)
        self._last_V = (x_rand.tobytes(), local.entry, self.nodes.n, V)   # near() reuses it when x_new = x_rand
        return int(np.argmin(V))

    def extend(self, i_near: int, x_rand, local, max_steps: int | None = None):
        """LQR steer from node i_near towards x_rand (step budget), cut before the first collision.
        On the linear models the target is first pulled towards the node so the inputs stay
        inside their limits (they scale with the offset; :func:`~.steering.extension`). Returns (states, controls, reached,
        cost, target) or None when not even one step is free."""
        sp, x0 = self.space, self.nodes.X[i_near]
        target = x_rand
        if self.max_attitude_step is not None and sp.attitude_indices.size:
            turn = float(np.max(np.abs(target[sp.attitude_indices] - x0[sp.attitude_indices])))
            if turn > self.max_attitude_step:   # the linear edge model holds for small turns only
                target = x0 + (self.max_attitude_step / turn) * (target - x0)
                local = sp.local(target)
        out, target = steering.extension(sp, x0, target, local, max_steps, self._about)
        if out is None:
            return None
        states, controls = out.trajectory(0)
        reached = bool(out.reached[0])
        budget = sp.steer_steps if max_steps is None else max_steps
        if len(controls) > budget:     # a fixed-time steer's best horizon may exceed the budget: cut there
            states, controls, reached = states[: budget + 1], controls[:budget], False
        first = int(self.checker.first_collision(states) if self._timed is None
                    else self._timed.first_collision(states, self.nodes.time(i_near)))
        if first <= 0:
            return None
        full = first == states.shape[0] - 1
        states, controls = states[: first + 1].copy(), controls[:first].copy()
        ref = target if self._about is None else self._about
        return states, controls, reached and full, sp.edge_cost(states, controls, ref), target

    def metric_to_all(self, x, local) -> np.ndarray:
        """(n,) V_x(node) for every node (:meth:`.tree.Tree.metric_to_all`: incremental per cache entry)."""
        return self.nodes.metric_to_all(x, local, self.space, self._about)

    def near(self, x_new, local) -> np.ndarray:
        """Near nodes: V_new(x') <= gamma (log n / n)^(1/n_x), or the k nearest; at most max_near."""
        n = self.nodes.n
        last = getattr(self, "_last_V", None)
        if last is not None and last[0] == np.asarray(x_new, float).tobytes() and last[1] == local.entry and last[2] == n:
            V = last[3]
        else:
            V = self.metric_to_all(x_new, local)
        if self.gamma is not None:
            radius = self.gamma * (math.log(n + 1) / (n + 1)) ** (1.0 / self.space.nx)
            idx = np.flatnonzero(V <= radius)
        else:
            k = self.k_nearest or int(math.ceil(math.e * (1.0 + 1.0 / self.space.nx) * math.log(n + 1)))
            k = min(k, n)
            # argpartition's order is kept: downstream ties (equal costs) are broken by it
            idx = np.argpartition(V, k - 1)[:k] if k < n else np.arange(n)
        if idx.size > self.max_near:
            idx = idx[np.argpartition(V[idx], self.max_near - 1)[: self.max_near]]
        return idx

    def choose_parent(self, x_new, local, near: np.ndarray, fallback):
        """(parent, edge_cost, states, controls) of the new node (:func:`.rewiring.choose_parent`)."""
        return rewiring.choose_parent(self, x_new, local, near, fallback)

    def collision_free(self, states, t0=None, steps=None) -> np.ndarray:
        """(m,) collision check of steered trajectories (m, N+1, d) at the checker's resolution;
        with moving keep-outs, at the times t0 (m,) + k dt the robot is there (``steps``: the
        length of each steer of a padded batch)."""
        if self._timed is None or t0 is None:
            return self.checker.trajectories_free(states)
        return self._timed.trajectories_free(states, t0, steps)

    def rewire(self, i_new: int, near: np.ndarray) -> int:
        """Near nodes re-parented through node ``i_new`` (:func:`.rewiring.rewire`); their number."""
        return rewiring.rewire(self, i_new, near)

    # ------------------------------------------------------------------ one iteration
    def iterate(self) -> bool:
        """One LQR-RRT* iteration; True when a node was added."""
        self.iterations += 1
        x_rand = self.sample()
        try:
            loc_rand = self.space.local(x_rand)
        except OmplLqrError:
            return False  # the model is not stabilisable there (e.g. near the Euler singularity)
        i_near = self.nearest(x_rand, loc_rand)
        to_goal = self._goal_x is not None and np.array_equal(x_rand, self._goal_x)
        # towards the goal, a longer budget so the closed loop can actually arrive
        budget = self.goal_steps_factor * self.space.steer_steps if to_goal else None
        ext = self.extend(i_near, x_rand, loc_rand, budget)
        if ext is None:
            return False
        states, controls, reached, ext_cost, target = ext
        x_new = states[-1]
        try:
            loc_new = self.space.local(x_new)
        except OmplLqrError:
            return False
        near = self.near(x_new, loc_new)
        parent, edge_cost, xs, us = self.choose_parent(x_new, loc_new, near, (i_near, states, controls, ext_cost))
        edge_target = target if (parent == i_near and xs is states) else x_new
        i_new = self.nodes.add(x_new, parent, self.nodes.cost[parent] + edge_cost, loc_new, (xs, us), edge_target)
        self.rewire(i_new, near)
        self._check_goal(i_new)
        if self.connect_goal and not self.nodes.at_goal[i_new]:
            self.connect_to_goal(i_new)
        return True

    def connect_to_goal(self, i: int) -> int:
        """Try the direct LQR steer node i -> goal; add a goal node when it is feasible,
        collision-free and beats the best solution. Returns the new node or -1."""
        if self._goal_x is None or self._goal_loc is None:
            return -1
        best = self.nodes.best_goal_cost()
        if self._goal_rest and best < math.inf and self.nodes.cost[i] + (1.0 - self.space.reach_tolerance - 1e-6) * \
                float(self.space.cost_to_go(self.nodes.X[i][None], self._goal_x, self._goal_loc)[0]) >= best:
            return -1   # exact: a linear steer that reaches a rest target costs >= (1 - tol) V_0
        out = self.space.steer_many(self.nodes.X[i][None], self._goal_x[None], self._goal_loc, self.space.connect_budget,
                                    self._about)
        total = self.nodes.cost[i] + float(out.cost[0])
        if not out.feasible()[0] or total >= best:
            return -1
        xs, us = out.trajectory(0)
        if not self.collision_free(xs[None], self.nodes.time(i))[0]:
            return -1
        j = self.nodes.add(self._goal_x.copy(), i, total, self._goal_loc, (xs.copy(), us.copy()))
        self._check_goal(j)
        self.goal_connections += 1
        return j

    def _improved_solution(self, reported: float) -> int:
        """The cheapest goal node below ``reported`` that passes :meth:`flight_ok`, or -1."""
        best, rejected = solution.cheapest_verified(self.nodes, reported, self.flight_ok)
        self.rejected_solutions += rejected
        return best

    def flight_ok(self, i: int) -> bool:
        """With linear steering and ``verify_nonlinear``: node i's path flown on the nonlinear model
        (:meth:`check_nonlinear`) is collision-free (stored in ``nonlinear_check``)."""
        if not self.verify_nonlinear or self.space.steer_model == "nonlinear":
            return True
        check = self.check_nonlinear(i)
        if check["collision_free"]:
            self.nonlinear_check = check
        return check["collision_free"]

    # ------------------------------------------------------------------ goal
    def _goal_setup(self, goal, si) -> None:
        self._goal = GoalTarget(goal, si, self.space)
        self._goal_x, self._goal_loc = self._goal.x, self._goal.local
        # fixed-time steers cost about the goal: the tree's cost is the linear model's flown cost
        self._about = self._goal_x if self.space.steer_model == "fixed_time" else None
        forms = self.space.entry(self._goal_loc.entry).forms if self._goal_loc is not None and \
            self.space.steer_model == "linear" and self.space.is_entry(self._goal_loc) else None
        self._goal_rest = forms is not None and not ((self._goal_x - forms.x_op) @ forms.drift).any()

    def _check_goal(self, i: int) -> None:
        self.nodes.at_goal[i], self.nodes.goal_distance[i] = self._goal.test(self.nodes.X[i])
        if self.nodes.at_goal[i] and self._timed is not None:   # the robot holds at the goal after arrival
            self.nodes.at_goal[i] = bool(self._timed.hold_free(self.nodes.X[i][None], self.nodes.time(i))[0])

    # ------------------------------------------------------------------ solution
    def solution_trajectory(self, i: int | None = None) -> Trajectory:
        """The dynamically feasible LQR trajectory of the best solution (or node i), kind "planned"."""
        i = self.best_node if i is None else i
        if i is None or i < 0:
            raise OmplLqrError("no solution yet: call solve() first")
        return solution.solution_trajectory(self.nodes, self.space, i, self.getName())

    def check_nonlinear(self, i: int | None = None) -> dict:
        """Node i's path (default: the best) flown on the nonlinear model with each edge's LQR
        controller (:func:`~.solution.fly_nonlinear`): collision_free, diverged, max_deviation,
        end_error, states."""
        free = None if self._timed is None else (lambda X: self._timed.trajectories_free(X, self.nodes.t0))
        return solution.fly_nonlinear(self.nodes, self.space, self.checker, self.best_node if i is None else i, free)

    def _report(self, si, pdef, i: int, approximate: bool, difference: float) -> None:
        path, states = solution.ompl_path(si, self.space, self.nodes, i)
        self._keep_states.append(states)
        pdef.addSolutionPath(path, approximate, float(difference), self.getName())

    # ------------------------------------------------------------------ OMPL entry point
    def solve(self, ptc):
        si, pdef = self.getSpaceInformation(), self.getProblemDefinition()
        t0 = time.perf_counter()
        if self.nodes.n == 0:
            pis = self.getPlannerInputStates()
            pis.restart()
            st = pis.nextStart()
            if st is None:
                return ob.PlannerStatus(ob.PlannerStatus.INVALID_START)
            x0 = self.space.to_numpy(st)
            if not self.checker.states_free(x0[None])[0]:
                return ob.PlannerStatus(ob.PlannerStatus.INVALID_START)
            try:
                loc0 = self.space.local(x0)
            except OmplLqrError:
                return ob.PlannerStatus(ob.PlannerStatus.INVALID_START)
            self._goal_setup(pdef.getGoal(), si)
            self.nodes.add(x0, -1, 0.0, loc0, (x0[None].copy(), np.zeros((0, self.space.nu))))
            self._check_goal(0)
        else:
            self._goal_setup(pdef.getGoal(), si)
        anchors = [self.nodes.X[0]] + ([self._goal_x] if self._goal_x is not None else [])
        self._box = self.space.sampling_box(anchors, self.attitude_band)
        # turns beyond the band: a share of the samples follows the interpolated attitude (.sampling)
        self._turn = Turn.between(self.nodes.X[0], self._goal_x, self.space.attitude_indices,
                                  self.checker.position_indices, self.attitude_band, self.interpolated_attitude)
        if not self._guide_searched and (self.corridor_bias > 0 or self.corridor_seed):
            self._guide_searched = True       # once per tree: the corridor search and the seeded chain
            self._guide = guide.build_guide(self, stop=ptc)
            if self._guide is not None and self.corridor_seed:
                guide.seed_tree(self, self._guide)
        reported = self.best_cost
        while not ptc():
            self.iterate()
            best = self._improved_solution(reported)
            if best >= 0:
                reported = float(self.nodes.cost[best])
                self.best_node, self.best_cost = best, reported
                self.solutions_found += 1
                if self.first_solution_time is None:
                    self.first_solution_time = time.perf_counter() - t0
                self._report(si, pdef, best, False, 0.0)
                if self.stop_on_first:
                    break
        if math.isfinite(reported):
            return ob.PlannerStatus(ob.PlannerStatus.EXACT_SOLUTION)
        if self.nodes.n <= 1:
            return ob.PlannerStatus(ob.PlannerStatus.TIMEOUT)
        closest = int(np.argmin(self.nodes.goal_distance[: self.nodes.n]))
        self.best_node = closest
        self._report(si, pdef, closest, True, float(self.nodes.goal_distance[closest]))
        return ob.PlannerStatus(ob.PlannerStatus.APPROXIMATE_SOLUTION)


    # ------------------------------------------------------------------ planner data
    def fill_planner_data(self, pd) -> None:
        """Vertices (start, goal-satisfying, others) and parent->child edges into ``pd``.
        (Not named getPlannerData: overriding that aborts the process in OMPL 2.0.1.)"""
        self._keep_states.append(solution.fill_planner_data(pd, self.getSpaceInformation(), self.space, self.nodes))
