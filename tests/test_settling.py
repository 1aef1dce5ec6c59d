"""Settling time (planning/settling.py) on responses whose settling time is known in closed form."""
from __future__ import annotations

import numpy as np
import pytest
from scipy.special import lambertw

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


def test_settling_time_first_order_sampled_coarsely_is_within_the_interpolation_error():
    """x(t) = x0 + (g - x0)(1 - e^{-(t - t0)/tau}) settles (2 %) at tau ln 50 after t0, for a step up or
    down. Sampled every dt on a grid that does not hit that instant, the linear interpolation of the
    convex |e(t)| crosses the band late by at most dt^2 e^{dt/tau} / (8 tau) (chord error over
    slope); reporting the first sample inside instead would be off by up to dt. Two channels: the
    slower one decides."""
    dt, t0 = 0.05, 3.0
    t = t0 + dt * (np.arange(200) + 0.37)
    taus, x0, goal = np.array([0.7, 0.3]), np.array([2.0, -1.0]), np.array([-1.0, 4.0])
    x = x0 + (goal - x0) * (1.0 - np.exp(-(t[:, None] - t0) / taus))
    exact = taus * np.log(50.0) - (t[0] - t0)          # counted from t[0], the first sample
    bound = dt**2 * np.exp(dt / taus) / (8 * taus)
    for j in range(2):
        ts = settling_time(t, x[:, [j]], goal[[j]], x_start=x0[[j]], atol=0.0)
        assert exact[j] <= ts <= exact[j] + bound[j]
        first_inside = t[np.argmax(np.abs(x[:, j] - goal[j]) <= 0.02 * abs(goal[j] - x0[j]))] - t[0]
        assert first_inside - ts > 10 * bound[j]        # this grid puts the first sample inside well past it
    assert settling_time(t, x, goal, x_start=x0, atol=0.0) == max(
        settling_time(t, x[:, [j]], goal[[j]], x_start=x0[[j]], atol=0.0) for j in range(2))


def test_settling_time_critically_damped_double_integrator():
    """Closed loop u = -w^2 (p - 1) - 2 w v on p'' = u: p(t) = 1 - (1 + w t) e^{-w t}; the 2 % settling
    time solves (1 + w T) e^{-w T} = 0.02, in closed form w T = -1 - W_{-1}(-0.02 / e) (Lambert W,
    lower branch: w T = 5.8339...). Simulated with our RK4 at h = 1 ms."""
    w = 2.0
    closed = DynamicsFunction(lambda x, u: np.array([x[1], -w * w * (x[0] - 1.0) - 2 * w * x[1]]), 2, 1)
    model = DiscreteModel(closed, 1e-3)
    xs = model.rollout([0.0, 0.0], np.zeros((8000, 1)))
    t = np.arange(len(xs)) * 1e-3
    exact = float(np.real(-1.0 - lambertw(-0.02 / np.e, -1))) / w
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
