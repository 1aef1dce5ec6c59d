"""The goal as LQR-RRT* sees it: a target state to steer to, its LQR, and the goal test of nodes.

OMPL hands the planner an ``ob.Goal``. Steering needs a state: the ``target`` of a region that has
one (:class:`~.problem.LQRGoalRegion`), the state of an ``ob.GoalState``, or one sample of an
``ob.GoalSampleableRegion``; any other goal has none (the planner then only tests nodes). A goal
with ``distances(X)`` is tested for many nodes in one call, any other through OMPL's
``isSatisfiedWithDistance``.
"""
from __future__ import annotations

import numpy as np
from ompl import base as ob

from ..errors import OmplLqrError


class GoalTarget:
    """``x``: the goal state (d,) or None; ``local``: its LQR (None when there is no state or the
    model cannot be stabilised there); :meth:`test` a node."""

    def __init__(self, goal, si, space):
        self.goal, self.space = goal, space
        self.x = None
        target = getattr(goal, "target", None)
        if target is not None:
            self.x = np.asarray(target, float)
        elif isinstance(goal, ob.GoalState):
            self.x = space.to_numpy(goal.getState())
        elif isinstance(goal, ob.GoalSampleableRegion):
            s = si.allocState()
            goal.sampleGoal(s)
            self.x = space.to_numpy(s)
        self._state = si.allocState()
        self.local = None
        if self.x is not None:
            try:
                self.local = space.local(self.x)
            except OmplLqrError:
                self.local = None

    def test(self, x) -> tuple[bool, float]:
        """(satisfied, distance) of the state ``x`` (d,)."""
        fn = getattr(self.goal, "distances", None)
        if fn is not None:
            sat, dist = fn(np.asarray(x)[None])
            return bool(sat[0]), float(dist[0])
        self.space.set_state(self._state, x)
        return self.goal.isSatisfiedWithDistance(self._state)
