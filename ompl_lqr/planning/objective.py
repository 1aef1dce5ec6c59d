"""The LQR cost as an OMPL optimisation objective, so stock planners optimise what LQR-RRT* does.

motionCost(a, b) = V_b(a) = 1/2 (a - b)' S_b (a - b): the LQR cost-to-go of steering a to b, S_b
the Riccati solution about b (cached per state in the :class:`~ompl_lqr.planning.space.LQRSpace`).
For a linear system this is exactly the closed-loop LQR cost of the edge LQR-RRT* would steer;
stateCost is 0. Both pure virtuals are defined (a missing one raises in C++: docs/planning.md, 'OMPL 2.0.1 from Python'), costToGo is
never called by C++ in OMPL 2.0.1. motionCostHeuristic is 0, trivially admissible (the LQR cost is
not a metric, so no cheaper bound is safe).
"""
from __future__ import annotations

import numpy as np
from ompl import base as ob


class LQRObjective(ob.OptimizationObjective):
    """Path cost = sum over segments of the LQR cost-to-go (see module docstring)."""

    def __init__(self, si, space):
        super().__init__(si)
        self.space = space
        self.setCostThreshold(ob.Cost(0.0))

    def stateCost(self, s):
        return ob.Cost(0.0)

    def motionCost(self, s1, s2):
        return ob.Cost(self.space.distance(self.space.to_numpy(s1), self.space.to_numpy(s2)))

    def motionCostHeuristic(self, s1, s2):
        return ob.Cost(0.0)


def path_cost(space, states) -> float:
    """The LQR cost of a path of planned states (n, d), evaluated like :class:`LQRObjective`:
    the same number for every planner's path, so costs compare across planners."""
    X = np.asarray(states, float)
    return float(sum(space.distance(X[k], X[k + 1]) for k in range(len(X) - 1)))
