"""Settling time (planning/settling.py) on responses whose settling time is known in closed form."""
from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import brentq

from ompl_lqr.errors import InputError
from ompl_lqr.model.discretize import DiscreteModel
from ompl_lqr.model.system import DynamicsFunction
from ompl_lqr.planning.settling import settling_time


def test_settling_time_first_order():
    tau = 0.7
    t = np.linspace(0.0, 10.0, 20001)
    y = 1.0 - np.exp(-t / tau)
    ts = settling_time(t, y[:, None], [1.0], atol=0.0)
    assert ts == pytest.approx(tau * np.log(50.0), abs=1e-5)


def test_settling_time_critically_damped_double_integrator():
    """Closed loop u = -w^2 (p - 1) - 2 w v on p'' = u: p(t) = 1 - (1 + w t) e^{-w t}; the 2 % settling
    time solves (1 + w T) e^{-w T} = 0.02 (w T = 5.834...). Simulated with our RK4 at h = 1 ms."""
    w = 2.0
    closed = DynamicsFunction(lambda x, u: np.array([x[1], -w * w * (x[0] - 1.0) - 2 * w * x[1]]), 2, 1)
    model = DiscreteModel(closed, 1e-3)
    xs = model.rollout([0.0, 0.0], np.zeros((8000, 1)))
    t = np.arange(len(xs)) * 1e-3
    exact = brentq(lambda T: (1 + w * T) * np.exp(-w * T) - 0.02, 0.1, 10.0)
    assert exact * w == pytest.approx(5.8339, abs=1e-3)
    assert settling_time(t, xs, [1.0, 0.0], channels=[0], atol=0.0) == pytest.approx(exact, abs=2e-6)


def test_settling_time_oscillation_uses_the_last_exit():
    t = np.linspace(0, 20, 40001)
    zeta, wn = 0.2, 1.5
    wd = wn * np.sqrt(1 - zeta**2)
    y = 1 - np.exp(-zeta * wn * t) * (np.cos(wd * t) + zeta / np.sqrt(1 - zeta**2) * np.sin(wd * t))
    ts = settling_time(t, y[:, None], [1.0], atol=0.0)
    after = t >= ts + 1e-3
    assert np.all(np.abs(y[after] - 1) <= 0.02)
    assert np.any(np.abs(y[(t < ts) & (t > ts - 0.05)] - 1) > 0.0199)   # it was just outside before
    assert ts > 4.0 / (zeta * wn) * 0.8   # near the envelope estimate 4 / (zeta wn) = 13.3 s


def test_settling_time_never_settled_is_inf_and_floor_band():
    t = np.linspace(0, 1, 11)
    assert settling_time(t, t[:, None], [2.0]) == float("inf")
    # a channel that does not move is judged by the absolute floor, not by a zero-width band
    x = np.column_stack([1 - np.exp(-5 * t), np.full_like(t, 0.003)])
    assert np.isfinite(settling_time(t, x, [1.0, 0.0], atol=0.01))
    with pytest.raises(InputError, match="fraction"):
        settling_time(t, x, [1.0, 0.0], fraction=2.0)
