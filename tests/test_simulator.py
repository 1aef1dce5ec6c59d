"""Closed-loop simulator: integration, saturation, noise/disturbance, failure handling, log files."""
from __future__ import annotations

import json

import numpy as np
import pytest

from ompl_lqr.control import Controller, StepInfo, make_controller
from ompl_lqr.control.reference import full_state_reference, rest_to_rest_reference, sample_on_grid
from ompl_lqr.control.simulator import SimulationLog, simulate
from ompl_lqr.errors import InputError
from ompl_lqr.model.examples import double_integrator
from ompl_lqr.model.limits import ActuatorLimits
from ompl_lqr.trajectory import Trajectory


class ConstantInput(Controller):
    name = "constant"

    def __init__(self, u, dt=0.1):
        self.u, self.dt = np.asarray(u, float), dt

    def reset(self, reference, x0):
        pass

    def step(self, t, x):
        return self.u.copy(), StepInfo(iterations=1)


class Exploding(ConstantInput):
    """Raises on some steps, returns NaN on others: the simulator must flag and carry on."""

    name = "exploding"

    def step(self, t, x):
        k = int(round(t / self.dt))
        if k == 3:
            raise RuntimeError("solver blew up")
        if k == 5:
            return np.full(self.u.size, np.nan), StepInfo()
        if k == 7:
            return self.u.copy(), StepInfo(status="failed", message="no solution")
        return self.u.copy(), StepInfo()


def _reference(system, duration=2.0, dt=0.1):
    goal = np.zeros(system.nx)
    goal[: system.nx // 2] = 0.3
    return rest_to_rest_reference(system, np.zeros(system.nx), goal, duration, dt)


def test_constant_input_matches_closed_form():
    sys = double_integrator(2)
    ref = _reference(sys)
    log = simulate(sys, ConstantInput([0.2, -0.1]), ref, np.zeros(4), substeps=3)
    T = log.t - log.t[0]
    assert np.allclose(log.x[:, 0], 0.5 * 0.2 * T**2) and np.allclose(log.x[:, 3], -0.1 * T)
    assert log.status == ["ok"] * log.steps and log.steps == 20


def test_saturation_clips_inputs_and_is_flagged():
    sys = double_integrator(1)
    ref = _reference(sys)
    log = simulate(sys, ConstantInput([5.0]), ref, limits=ActuatorLimits.symmetric(1.0))
    assert np.all(log.u == 1.0) and np.all(log.u_commanded == 5.0)
    assert all("saturated" in f for f in log.flags)
    free = simulate(sys, ConstantInput([5.0]), ref, limits=ActuatorLimits.symmetric(1.0), saturate=False)
    assert np.all(free.u == 5.0)


def test_failures_are_flagged_and_the_run_continues():
    sys = double_integrator(1)
    ref = _reference(sys)
    log = simulate(sys, Exploding([0.1]), ref)
    assert log.steps == 20
    assert log.flagged_steps().tolist() == [3, 5, 7]
    assert "exception" in log.flags[3] and "RuntimeError: solver blew up" in log.messages[3]
    assert "non_finite_input" in log.flags[5]
    for k in (3, 5, 7):
        assert log.status[k] == "failed" and "simulator_fallback" in log.flags[k]
        assert np.allclose(log.u[k], ref.input_at(log.t[k]))   # default fallback: feed-forward
    assert np.all(np.isfinite(log.x))
    assert log.summary()["status_counts"] == {"ok": 17, "failed": 3}


def test_noise_and_disturbance_are_seeded():
    sys = double_integrator(2)
    ref = _reference(sys)
    lqr = make_controller("lqr", sys, dt=0.1)
    runs = [simulate(sys, lqr, ref, state_noise=0.01, disturbance=[0.05, 0.0], rng=np.random.default_rng(3))
            for _ in range(2)]
    assert np.array_equal(runs[0].x, runs[1].x)
    other = simulate(sys, lqr, ref, state_noise=0.01, disturbance=[0.05, 0.0], rng=np.random.default_rng(4))
    assert not np.array_equal(runs[0].x, other.x)
    with pytest.raises(InputError, match="rng"):
        simulate(sys, lqr, ref, state_noise=0.01)
    # a constant push: the open-loop displacement grows by 1/2 d t^2
    pushed = simulate(sys, ConstantInput([0.0, 0.0]), ref, disturbance=lambda t, x: np.array([0.1, 0.0]))
    assert np.isclose(pushed.x[-1, 0], 0.5 * 0.1 * 2.0**2)


def test_log_round_trip_and_flown_trajectory(tmp_path):
    sys = double_integrator(1)
    ref = _reference(sys)
    log = simulate(sys, Exploding([0.1]), ref)
    paths = log.save(tmp_path, stem="run")
    flown = Trajectory.load(paths["trajectory"])
    assert flown.kind == "flown" and np.allclose(flown.x, log.x)
    again = SimulationLog.load(paths["log"])
    assert again.status == log.status and again.flags == log.flags and np.allclose(again.u, log.u)
    summary = json.loads(paths["summary"].read_text())
    assert summary["steps"] == 20 and summary["status_counts"]["failed"] == 3
    assert not list(tmp_path.glob(".*"))   # no temporary files left behind


def test_rest_to_rest_reference_is_dynamically_consistent(astrobee):
    goal = astrobee.hover_state((0.3, -0.2, 0.1), (0.1, -0.05, 0.3), (0.4, -0.2))
    T = 4.0
    ref = rest_to_rest_reference(astrobee, astrobee.hover_state(), goal, T, 0.2)
    nq = astrobee.nx // 2
    for k in (3, 10, 17):   # f(x, u) reproduces the quintic's velocity and acceleration
        s = ref.t[k] / T
        acc = (60 * s - 180 * s**2 + 120 * s**3) / T**2 * goal[:nq]
        xdot = astrobee.f(ref.x[k], ref.u[k])
        assert np.allclose(xdot[:nq], ref.x[k, nq:], atol=1e-12)
        assert np.allclose(xdot[nq:], acc, atol=1e-8)
    assert np.allclose(ref.x[-1], goal) and np.allclose(ref.x[0], 0)


def test_reference_helpers(astrobee):
    base = Trajectory(np.arange(3.0), np.ones((3, 12)), np.ones((3, 6)), {"kind": "retimed"})
    full = full_state_reference(base, astrobee, joint_targets=[0.7, 0.0])
    assert full.x.shape == (3, 16) and np.allclose(full.x[:, astrobee.layout.joints], [0.7, 0.0])
    assert np.allclose(full.x[:, astrobee.layout.base_states], 1.0) and np.allclose(full.u[:, 6:], 0)
    with pytest.raises(InputError, match="reference.x"):
        full_state_reference(Trajectory(np.arange(3.0), np.ones((3, 5)), np.ones((3, 6))), astrobee)
    with pytest.raises(InputError, match="retime"):
        sample_on_grid(Trajectory(np.arange(3.0), np.ones((3, 2)), np.ones((3, 1)), {"kind": "smoothed"}), 0.1)
    grid = sample_on_grid(Trajectory(np.array([0.0, 1.0]), [[0.0], [1.0]], [[2.0], [3.0]]), 0.25, tail=2)
    assert np.allclose(grid.xs[:, 0], [0, 0.25, 0.5, 0.75, 1, 1, 1])
    assert np.allclose(grid.us[:5, 0], [2, 2, 2, 2, 3]) and np.allclose(grid.us[5:], 0)
    assert grid.index(10.0) == 4 and grid.index(-1.0) == 0


def test_actuators_hold_u0_until_the_first_input_lands():
    """Under a one-step delay the first step flies ``u0`` (default: the reference's first input)."""
    from ompl_lqr.control.realtime import ComputationDelay

    sys = double_integrator(2)
    base = _reference(sys)
    ref = Trajectory(base.t, base.x, np.full_like(base.u, 0.3))     # a reference that starts pushing
    delay = ComputationDelay("fixed", 0.1)
    held = simulate(sys, ConstantInput([0.2, -0.1]), ref, np.zeros(4), delay=delay, u0=np.zeros(2))
    assert np.allclose(held.x[1], 0.0) and np.allclose(held.u[0], 0.0)
    default = simulate(sys, ConstantInput([0.2, -0.1]), ref, np.zeros(4), delay=delay)
    assert np.allclose(default.u[0], ref.u[0]) and not np.allclose(default.x[1], 0.0)
    np.testing.assert_allclose(held.u[1], [0.2, -0.1])
    with pytest.raises(InputError, match="u0"):
        simulate(sys, ConstantInput([0.2, -0.1]), ref, np.zeros(4), delay=delay, u0=np.zeros(3))
