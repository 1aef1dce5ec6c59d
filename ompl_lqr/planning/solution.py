"""What LQR-RRT* hands out from its tree: the solution trajectory, its flight on the nonlinear model,
and the OMPL views (a ``PathGeometric``, ``PlannerData``).

OMPL 2.0.1 from Python: a ``PlannerDataVertex`` does not copy its state and a reported path keeps
pointers to its states, so every OMPL state made here is returned to the caller to keep alive.
``getPlannerData`` must not be overridden (it aborts the process), hence :func:`fill_planner_data`.
"""
from __future__ import annotations

import numpy as np
from ompl import base as ob
from ompl import geometric as og

from ..trajectory import Trajectory
from .tree import Tree


def solution_trajectory(tree: Tree, space, i: int, planner: str) -> Trajectory:
    """The dynamically feasible LQR trajectory root -> node i (kind "planned", full state)."""
    xs, us = tree.dense_path(i)
    traj = space.to_trajectory(xs, us, {"planner": planner, "cost": float(tree.cost[i]), "nodes": tree.path(i),
                                        "start_time": tree.t0, "node_times": tree.time(np.array(tree.path(i))).tolist()})
    traj.t = traj.t + tree.t0     # the planner's clock: the root arrives at the problem's start time
    return traj


def cheapest_verified(tree: Tree, reported: float, flight_ok) -> tuple[int, int]:
    """(the cheapest goal node costing less than ``reported`` whose ``flight_ok(i)`` holds, or -1;
    how many were rejected). Rejected goal nodes leave the goal set."""
    rejected = 0
    while True:
        b = tree.best_goal_node()
        if b < 0 or tree.cost[b] >= reported - 1e-12:
            return -1, rejected
        if flight_ok(b):
            return b, rejected
        tree.at_goal[b] = False
        rejected += 1


def fly_nonlinear(tree: Tree, space, checker, i: int, free=None) -> dict:
    """Fly node i's path on the NONLINEAR model with each edge's LQR controller
    (u = clip(K (x - edge target)), same step counts; fixed-time edges: the planned inputs plus
    K (x - planned state)) and compare with the planned (linear
    closed-loop) path: ``collision_free`` of the flown path (by ``free(states (1, N+1, d))``, the
    time-aware check of a moving scene; default the checker's), ``diverged``, ``max_deviation``
    (max state error norm), ``end_error`` (flown end vs node i), ``states`` (flown, (N+1, d))."""
    chain = tree.path(i)
    steps = [len(tree.edges[j][1]) for j in chain[1:]]
    planned, controls = tree.dense_path(i)
    if space.steer_model == "fixed_time":   # open-loop plans: track them with each edge's LQR gain
        flown, _ = space.follow_nonlinear(planned, controls, np.repeat(tree.K[chain[1:]], steps, axis=0))
    else:
        flown, _ = space.track_nonlinear(tree.X[chain[0]], tree.edge_target[chain[1:]], steps)
    if len(flown) < len(planned):   # the flight diverged: rejected explicitly (no overflow on the way)
        return {"collision_free": False, "diverged": True, "max_deviation": float("inf"),
                "end_error": float("inf"), "states": flown}
    err = np.linalg.norm(flown - planned, axis=1)
    free = checker.trajectories_free if free is None else free
    return {"collision_free": bool(free(flown[None])[0]), "diverged": False,
            "max_deviation": float(err.max()), "end_error": float(err[-1]), "states": flown}


def ompl_path(si, space, tree: Tree, i: int):
    """(``og.PathGeometric`` of the dense path root -> node i, its OMPL states to keep alive)."""
    xs, _ = tree.dense_path(i)
    states = [space.new_state(si, x) for x in xs]
    return og.PathGeometric(si, states), states


def fill_planner_data(pd, si, space, tree: Tree) -> list:
    """Vertices (start, goal-satisfying, others) and parent->child edges into ``pd``; returns the
    OMPL states to keep alive."""
    states = [space.new_state(si, x) for x in tree.X[: tree.n]]
    index = []
    for i, s in enumerate(states):
        v = ob.PlannerDataVertex(s)
        if i == 0:
            index.append(pd.addStartVertex(v))
        elif tree.at_goal[i]:
            index.append(pd.addGoalVertex(v))
        else:
            index.append(pd.addVertex(v))
    for i in range(1, tree.n):
        pd.addEdge(index[int(tree.parent[i])], index[i])
    return states
