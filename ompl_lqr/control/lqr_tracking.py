"""Time-varying LQR tracking of a reference (the paper's Eqs. rit1-rit3 applied along the plan).

In :meth:`reset` the model is linearised along the reference sampled every ``dt`` (affine term g
included), the terminal weight is the DARE solution about the reference's end, and
:func:`~ompl_lqr.lqr.solve_ltv_lqr` gives gains K_k, l_k. Then
``u = u_ref,k + K_k (x - x_ref,k) + l_k``; past the end the infinite-horizon gain about the final
state holds the robot there. Inputs are clipped to the input box (flag "saturated").
"""
from __future__ import annotations

import time

import numpy as np

from ..validation import as_array
from ..lqr import QuadraticCost, solve_ltv_lqr
from .base import Controller, StepInfo, register_controller, tracking_problem
from .reference import sample_on_grid


@register_controller("lqr")
class LQRTracking(Controller):
    """LTV-LQR tracking; settings are the common ones of :func:`tracking_problem`."""

    name = "lqr"

    def __init__(self, system, *, clip: bool = True, max_time: float | None = None, **settings):
        # max_time (the real-time guard every controller takes, realtime.py) is not needed: a step is
        # a few matrix products with gains computed in reset()
        self.problem = tracking_problem(system, **settings)
        self.dt = self.problem.dt
        self.clip = bool(clip)
        self.grid = None
        self.solution = None
        self.final = None

    def reset(self, reference, x0=None) -> None:
        p = self.problem
        grid = sample_on_grid(reference, p.dt)
        A, B, g = grid.linearize(p.model)
        self.final = p.terminal_lqr(grid.xs[-1], grid.us[-1])
        QN = p.weights.QN if p.weights.QN is not None else self.final.S
        cost = QuadraticCost.create(A.shape[0], p.weights.Q, p.weights.R, QN=QN)
        self.solution = solve_ltv_lqr(A, B, cost, g)
        self.grid = grid

    def gain(self, k: int) -> np.ndarray:
        """K_k (the infinite-horizon gain past the end)."""
        return self.solution.K[k] if k < self.solution.N else self.final.K

    def step(self, t: float, x) -> tuple[np.ndarray, StepInfo]:
        if self.grid is None:
            raise RuntimeError("LQRTracking.step before reset(reference, x0)")
        start = time.perf_counter()
        x = as_array(x, "x", (self.problem.nx,))
        k = max(int(round((t - self.grid.t0) / self.dt)), 0)
        if k < self.solution.N:
            u = self.grid.us[k] + self.solution.K[k] @ (x - self.grid.xs[k]) + self.solution.l[k]
        else:
            u = self.grid.us[-1] + self.final.K @ (x - self.grid.xs[-1])
        info = StepInfo(iterations=0, status="ok")
        if self.clip and self.problem.inputs.bounded:
            clipped = self.problem.inputs.clip(u)
            if np.any(clipped != u):
                info.flags.append("saturated")
            u = clipped
        if len(self.problem.keepouts):
            info.constraints["min_keepout"] = self.problem.keepouts.min_value(x, t)
        info.solve_time = time.perf_counter() - start
        return u, info
