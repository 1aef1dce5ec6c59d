"""Real-time execution: the computation-delay model of the simulator, deadline misses, the time
budgets each controller gets, and delay compensation (checked against plain closed forms)."""
from __future__ import annotations

import time

import numpy as np
import pytest

from ompl_lqr.control import Controller, StepInfo, make_controller
from ompl_lqr.control.realtime import (GUARDED, ITERATION_CAPS, ComputationDelay, DelayCompensated, compensated,
                                       deadline_report, realtime_settings, time_budget)
from ompl_lqr.control.reference import rest_to_rest_reference
from ompl_lqr.control.simulator import simulate
from ompl_lqr.errors import InputError
from ompl_lqr.model.discretize import rk4_step
from ompl_lqr.model.examples import double_integrator


class Counting(Controller):
    """Returns u_k = (k + 1) * a at step k (1-D double integrator: a scalar force); optional
    per-step sleep [s] to miss a deadline on purpose."""

    name = "counting"

    def __init__(self, a=0.1, dt=0.1, sleep=None):
        self.a, self.dt, self.sleep = a, dt, sleep or {}
        self.calls = []

    def reset(self, reference, x0):
        self.k = 0

    def step(self, t, x):
        self.calls.append((t, np.array(x)))
        if self.k in self.sleep:
            time.sleep(self.sleep[self.k])
        self.k += 1
        return np.array([self.k * self.a]), StepInfo()


def _line(system, duration=1.0):
    return rest_to_rest_reference(system, np.zeros(system.nx), np.r_[np.zeros(system.nx // 2), np.zeros(system.nx // 2)],
                                  duration, 0.1)


def _double_integrator_steps(us, dt, pieces=None):
    """Closed form: position/velocity of a unit mass under piecewise-constant forces (dt each, or
    (duration, force) pieces)."""
    p = v = 0.0
    for d, u in (pieces if pieces is not None else [(dt, u) for u in us]):
        p, v = p + v * d + 0.5 * u * d * d, v + u * d
    return p, v


def test_delay_parsing_and_latency():
    assert ComputationDelay.parse("none") is None
    assert ComputationDelay.parse("step") == ComputationDelay() and ComputationDelay().latency_for(0.1, 0.5) == 0.1
    assert ComputationDelay.parse("0.03").latency_for(0.1, 0.0) == pytest.approx(0.03)
    assert ComputationDelay.parse("0.3").latency_for(0.1, 0.0) == pytest.approx(0.1)     # at most a period
    measured = ComputationDelay.parse("measured")
    assert measured.latency_for(0.1, 0.02) == 0.02 and measured.latency_for(0.1, 0.4) == 0.1
    assert ComputationDelay().reproducible and not measured.reproducible
    for bad in ("soon", "-0.1", "nan"):
        with pytest.raises(InputError, match="delay"):
            ComputationDelay.parse(bad)
    with pytest.raises(InputError, match="delay.mode"):
        ComputationDelay("sometimes")


def test_one_step_late_inputs_match_the_closed_form():
    """With the default delay, the input computed at t_k acts over [t_{k+1}, t_{k+2}); over the
    first step the reference's input (0 here) holds. Positions against the closed form."""
    sys = double_integrator(1)
    ref = _line(sys)
    log = simulate(sys, Counting(), ref, np.zeros(2), delay=ComputationDelay(), substeps=3)
    applied = [0.0] + [0.1 * (k + 1) for k in range(log.steps - 1)]
    np.testing.assert_allclose(log.u[:, 0], applied)
    np.testing.assert_allclose(log.u_commanded[:, 0], 0.1 * np.arange(1, log.steps + 1))
    for k in (1, 4, log.steps):
        p, v = _double_integrator_steps(applied[:k], 0.1)
        assert log.x[k, 0] == pytest.approx(p, abs=1e-12) and log.x[k, 1] == pytest.approx(v, abs=1e-12)
    assert log.summary()["realtime"]["delay"] == "fixed 100 ms (one step late)"
    instant = simulate(sys, Counting(), ref, np.zeros(2), substeps=3)
    np.testing.assert_allclose(instant.u[:, 0], 0.1 * np.arange(1, instant.steps + 1))   # the old behaviour


def test_fractional_latency_switches_the_input_inside_the_step():
    sys = double_integrator(1)
    log = simulate(sys, Counting(), _line(sys), np.zeros(2), delay=ComputationDelay("fixed", 0.03), substeps=4)
    pieces = [(0.03, 0.0), (0.07, 0.1), (0.03, 0.1), (0.07, 0.2), (0.03, 0.2), (0.07, 0.3)]
    p, v = _double_integrator_steps(None, None, pieces)
    assert log.x[3, 0] == pytest.approx(p, abs=1e-12) and log.x[3, 1] == pytest.approx(v, abs=1e-12)


def test_deadline_miss_is_counted_and_under_a_fixed_latency_changes_nothing():
    """Step 2 computes 0.5 s against a 0.25 s deadline (the others take microseconds: wide margins
    for a loaded machine): flagged and counted; under the fixed one-step latency the flight does not
    depend on it (the input still lands one step later, the run stays reproducible)."""
    sys = double_integrator(1)
    ref = _line(sys)
    log = simulate(sys, Counting(sleep={2: 0.5}), ref, np.zeros(2), delay=ComputationDelay(), deadline=0.25)
    assert "deadline_miss" in log.flags[2] and "simulator_fallback" not in log.flags[2]
    np.testing.assert_allclose(log.u[:, 0], [0.0] + [0.1 * (k + 1) for k in range(log.steps - 1)])
    rt = log.summary()["realtime"]
    assert rt["misses"] == 1 and rt["miss_steps"] == [2] and rt["compute_ms"]["max"] >= 500.0
    assert rt["reproducible"] and rt["deadline_ms"] == pytest.approx(250.0)
    # it slept: wall clock, not CPU (on a shared machine: the scheduler's miss, not the controller's)
    assert rt["cpu_misses"] == 0 and rt["cpu_ms"]["max"] < 250.0
    instant = simulate(sys, Counting(sleep={2: 0.5}), ref, np.zeros(2), deadline=0.25)
    assert "deadline_miss" in instant.flags[2] and instant.u[2, 0] == pytest.approx(0.3)


def test_under_the_measured_delay_a_late_input_never_lands():
    """Measured delay: step 2's 0.5 s computation holds the previous input (0.2) over the whole
    step and its own (0.3) is dropped for the fallback's (the reference's feed-forward, 0)."""
    sys = double_integrator(1)
    log = simulate(sys, Counting(sleep={2: 0.5}), _line(sys), np.zeros(2), delay=ComputationDelay("measured"),
                   deadline=0.25)
    assert {"deadline_miss", "simulator_fallback"} <= set(log.flags[2])
    assert log.u[1, 0] == pytest.approx(0.2) and log.u[2, 0] == pytest.approx(0.2) and log.u[3, 0] == pytest.approx(0.4)
    assert log.u_commanded[2, 0] == pytest.approx(0.3) and not log.summary()["realtime"]["reproducible"]


class Planning(Counting):
    """Also reports a plan: inputs 10 k + 0, 10 k + 1, ... for this step and the next ones."""

    def step(self, t, x):
        u, info = super().step(t, x)
        info.planned_inputs = (10.0 * (self.k - 1) + np.arange(5.0))[:, None]
        return u, info


def test_a_missed_step_flies_the_next_input_of_the_last_plan_on_time():
    """Measured delay, steps 2 and 3 miss: each flies stage k - 1 of step 1's plan (11, 12) instead
    of its late input; step 3's whole interval holds 11."""
    sys = double_integrator(1)
    log = simulate(sys, Planning(sleep={2: 0.5, 3: 0.5}), _line(sys), np.zeros(2),
                   delay=ComputationDelay("measured"), deadline=0.25)
    assert log.u[3, 0] == 11.0 and log.u[4, 0] == pytest.approx(0.5)
    for k in (2, 3):
        assert {"deadline_miss", "previous_plan_input"} <= set(log.flags[k]) and "simulator_fallback" not in log.flags[k]


def test_deadline_report_counts_against_the_deadline():
    rep = deadline_report(np.array([0.01, 0.2, 0.05, 0.11]), 0.1, [[], ["time_guard"], [], []])
    assert rep["misses"] == 2 and rep["miss_steps"] == [1, 3] and rep["time_guard_steps"] == 1
    assert rep["compute_ms"]["max"] == pytest.approx(200.0)
    assert rep["compute_ms"]["p99"] == pytest.approx(np.percentile([10, 200, 50, 110], 99))


def test_delay_compensation_predicts_the_state_when_the_input_lands():
    """DelayCompensated hands its inner controller the state RK4-predicted over the latency with the
    held input, and the time t + latency; on a double integrator the prediction is exact."""
    sys = double_integrator(1)
    inner = Counting()
    comp = DelayCompensated(inner, sys, 0.1, substeps=2)
    log = simulate(sys, comp, _line(sys), np.array([0.2, -0.1]), delay=ComputationDelay())
    for k, (t, seen) in enumerate(inner.calls[:5]):
        assert t == pytest.approx(log.t[k] + 0.1)
        held = log.u[k]              # what acts over [t_k, t_k+1): the previous input
        x_pred = rk4_step(sys.f, rk4_step(sys.f, log.x[k], held, 0.05), held, 0.05)
        np.testing.assert_allclose(seen, x_pred, atol=1e-12)
        np.testing.assert_allclose(seen, log.x[k + 1], atol=1e-12)   # exact model: it is the next state
    assert comp.name == "counting" and comp.a == 0.1                  # the rest is the inner controller's
    assert compensated(inner, sys, None, 0.1) is inner and compensated(inner, sys, ComputationDelay("measured"), 0.1) is inner
    assert compensated(inner, sys, ComputationDelay("fixed", 0.03), 0.1).latency == pytest.approx(0.03)


def test_delay_compensation_recovers_tracking_lost_to_the_delay():
    """Stiff LQR tracking (nearly dead-beat gains) of a 1 m move on a double integrator: one step of
    latency uncompensated destabilises it; compensated it tracks nearly as well as with instant inputs."""
    sys = double_integrator(1)
    stiff = {"Q": np.diag([1e4, 1e2]), "R": np.array([[1e-2]])}
    ref = rest_to_rest_reference(sys, np.zeros(2), np.array([1.0, 0.0]), 3.0, 0.05)
    x0 = np.array([0.15, 0.0])

    def err(ctrl, delay):   # RMS position error
        e = simulate(sys, ctrl, ref, x0, duration=4.0, delay=delay).tracking_error(slice(0, 1))
        return float(np.sqrt(np.mean(e**2)))

    instant = err(make_controller("lqr", sys, limits=None, weights=stiff), None)
    late = err(make_controller("lqr", sys, limits=None, weights=stiff), ComputationDelay())
    compensated = err(DelayCompensated(make_controller("lqr", sys, limits=None, weights=stiff), sys, 0.1), ComputationDelay())
    assert late > 100 * instant                 # uncompensated the stiff loop goes unstable
    assert compensated < 1.5 * instant


def test_every_controller_gets_a_budget_scaled_to_the_deadline():
    assert time_budget(0.1) == pytest.approx(0.08)
    panoc = realtime_settings("nmpc", 0.1)
    assert panoc["max_time"] == pytest.approx(0.08)
    assert panoc["max_iter"] == ITERATION_CAPS["nmpc"]["max_iter"]
    slow = realtime_settings("nmpc", 0.2)                             # twice the period: twice the caps
    assert slow["solver_options"]["panoc"]["max_iter"] == 2 * panoc["solver_options"]["panoc"]["max_iter"]
    assert realtime_settings("ltv-mpc", 0.1) == {"max_time": pytest.approx(0.08), "osqp": {"max_iter": 1500}}
    assert "max_time" not in realtime_settings("nmpc-ms", 0.1)        # sqpmethod cannot stop on the clock
    assert set(GUARDED) <= set(ITERATION_CAPS) | {"lqr"}
    with pytest.raises(InputError, match="deadline"):
        time_budget(0.0)


def test_lqr_and_ltv_mpc_take_the_guard():
    sys = double_integrator(2)
    make_controller("lqr", sys, max_time=0.06)
    ctrl = make_controller("ltv-mpc", sys, max_time=0.06, horizon=5)
    assert ctrl.osqp_settings["time_limit"] == pytest.approx(0.06)
    with pytest.raises(InputError, match="max_time"):
        make_controller("ltv-mpc", sys, max_time=-1.0)
