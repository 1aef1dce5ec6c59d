"""Fault injection: solver failures through the controllers' own failure paths, actuator
degradation, impulses, state noise, model mismatch; every one flagged in the simulation log."""
from __future__ import annotations

import numpy as np
import pytest

from _nmpc_world import KEEP, LIMITS, drag_dynamics, drag_plant
from ompl_lqr.control import make_controller
from ompl_lqr.control.faults import (ActuatorDegradation, FaultPlan, Impulses, ModelMismatch, SolverFaults,
                                     StateNoise, perturbed_robot)
from ompl_lqr.control.reference import rest_to_rest_reference
from ompl_lqr.control.simulator import simulate
from ompl_lqr.errors import InputError, SceneError
from ompl_lqr.mission.scenario import Scenario
from ompl_lqr.model.examples import double_integrator
from ompl_lqr.model.limits import ActuatorLimits
from test_simulator import ConstantInput as Push


@pytest.fixture(scope="module")
def drag():
    plant = drag_plant()
    ref = rest_to_rest_reference(plant, np.zeros(6), np.r_[2.0, 0, 0, 0, 0, 0], 5.0, dt=0.05)
    ref.meta["kind"] = "retimed"
    return plant, ref


@pytest.mark.parametrize("kind", ["nan", "timeout", "infeasible"])
def test_solver_faults_at_chosen_steps_run_the_nmpc_failure_path(drag, kind):
    plant, ref = drag
    ctrl = make_controller("nmpc-ms", plant, dynamics=drag_dynamics(), keepouts=KEEP, limits=LIMITS, compiled=False)
    plan = FaultPlan(solver=SolverFaults(kind, steps=(5, 6, 20)))
    log = simulate(plant, plan.wrap(ctrl), ref, duration=4.0, substeps=4, keepouts=KEEP, faults=plan)
    hit = [k for k, f in enumerate(log.flags) if f"injected_{kind}" in f]
    assert hit == [5, 6, 20]
    for k in hit:
        assert log.status[k] == ("timeout" if kind == "timeout" else "fallback")
        assert "shifted_plan" in log.flags[k]                 # the NMPC's own fallback, not the simulator's
        assert "simulator_fallback" not in log.flags[k]
    # the shifted plan is the previous solution one stage on: step 5 flies stage 1 of step 4's plan
    assert np.all(np.isfinite(log.u)) and log.keepout_margin.min() >= 0.0
    assert all(s == "ok" for k, s in enumerate(log.status) if k not in hit)
    assert log.meta["faults"]["solver"]["steps"] == [5, 6, 20]


def test_solver_faults_on_ltv_mpc_use_its_previous_plan(astrobee):
    ref = rest_to_rest_reference(astrobee, astrobee.hover_state(), astrobee.hover_state((0.4, 0.1, 0.0)), 5.0, 0.1)
    ctrl = make_controller("ltv-mpc", astrobee, horizon=8)
    log = simulate(astrobee, FaultPlan(solver=SolverFaults("infeasible", steps=(3,))).wrap(ctrl), ref, duration=2.0)
    assert log.status[3] == "fallback" and "injected_infeasible" in log.flags[3] and "previous_plan" in log.flags[3]
    # a controller without a failure path of its own: NaN, and the simulator's fallback flies
    lqr = FaultPlan(solver=SolverFaults("nan", steps=(2,))).wrap(make_controller("lqr", astrobee))
    log = simulate(astrobee, lqr, ref, duration=1.0)
    assert log.status[2] == "failed" and {"injected_nan", "simulator_fallback"} <= set(log.flags[2])


def test_random_solver_faults_are_seeded_and_at_the_rate_asked():
    sys = double_integrator(1)
    ref = rest_to_rest_reference(sys, np.zeros(2), np.zeros(2), 40.0, 0.1)

    def faulted(seed, stream):
        plan = FaultPlan(solver=SolverFaults("nan", probability=0.2), seed=seed).at(0.0, stream)
        log = simulate(sys, plan.wrap(Push([0.0])), ref)
        return [k for k, f in enumerate(log.flags) if "injected_nan" in f]

    a, b, c = faulted(3, 1), faulted(3, 1), faulted(3, 2)
    assert a == b and a != c
    assert 0.12 * 400 < len(a) < 0.28 * 400


def test_actuator_degradation_halves_the_limit_from_its_onset():
    sys = double_integrator(1)
    ref = rest_to_rest_reference(sys, np.zeros(2), np.zeros(2), 2.0, 0.1)
    limits = ActuatorLimits.symmetric([1.0])
    plan = FaultPlan(actuator=ActuatorDegradation(at=1.2, scale=0.5, inputs=("force",))).at(0.7, 0)  # on the run's clock 0.5 s
    log = simulate(sys, Push([0.9]), ref, limits=limits, faults=plan, saturate=True)
    onset = int(round(0.5 / 0.1))
    assert np.all(log.u[:onset, 0] == 0.9) and np.all(log.u[onset:, 0] == 0.5)
    assert all("actuator_degraded" in f for f in log.flags[onset:])
    assert not any("actuator_degraded" in f for f in log.flags[:onset])
    assert "saturated" in log.flags[onset]


def test_impulse_changes_the_velocity_by_impulse_over_mass():
    """A 0.3 N s impulse on a free unit mass, 0.5 s into the run, at rest before: the velocity
    jumps by 0.3 m/s over that one step and stays."""
    sys = double_integrator(3)
    ref = rest_to_rest_reference(sys, np.zeros(6), np.zeros(6), 1.5, 0.1)
    plan = FaultPlan(impulse=Impulses((0.3, 0.0, -0.1), times=(0.5,)))
    log = simulate(sys, Push(np.zeros(3)), ref, faults=plan)
    k = 5
    assert [i for i, f in enumerate(log.flags) if "injected_impulse" in f] == [k]
    np.testing.assert_allclose(log.x[k, 3:], 0.0, atol=1e-12)
    np.testing.assert_allclose(log.x[k + 1:, 3], 0.3, atol=1e-12)
    np.testing.assert_allclose(log.x[k + 1:, 5], -0.1, atol=1e-12)
    periodic = Impulses((1.0, 0, 0), every=0.4, first=0.2)
    assert [t for t in np.arange(0, 2.0, 0.1) if periodic.hits(t, 0.1)] == pytest.approx([0.2, 0.6, 1.0, 1.4, 1.8])


def test_state_noise_is_seeded_per_group_and_flagged(astrobee):
    ref = rest_to_rest_reference(astrobee, astrobee.hover_state(), astrobee.hover_state(), 1.0, 0.1)

    class Seeing(Push):
        def step(self, t, x):
            self.seen.append(np.array(x))
            return super().step(t, x)

    plan = FaultPlan(noise=StateNoise({"position": 0.01}), seed=5)
    runs = []
    for _ in range(2):
        ctrl = Seeing(np.zeros(astrobee.nu))
        ctrl.seen = []
        log = simulate(astrobee, ctrl, ref, faults=plan)
        runs.append(np.array(ctrl.seen) - log.x[:-1])
    np.testing.assert_array_equal(runs[0], runs[1])
    noise = runs[0]
    assert np.all(noise[:, 3:] == 0) and 0.004 < noise[:, :3].std() < 0.02
    assert all("injected_noise" in f for f in log.flags)
    with pytest.raises(InputError, match="faults.noise.speed"):
        StateNoise({"speed": 0.1})


def test_perturbed_robot_scales_masses_and_inertias(astrobee):
    plant = perturbed_robot(astrobee, mass=0.2, inertia=-0.2)
    assert plant.total_mass() == pytest.approx(1.2 * astrobee.total_mass())
    for j in range(1, astrobee.pin_model.njoints):
        np.testing.assert_allclose(plant.pin_model.inertias[j].inertia, 0.8 * astrobee.pin_model.inertias[j].inertia)
        np.testing.assert_allclose(plant.pin_model.inertias[j].lever, astrobee.pin_model.inertias[j].lever)
    # every mass and inertia x 1.2: the mass matrix x 1.2, so at rest every acceleration / 1.2
    heavy = perturbed_robot(astrobee, mass=0.2, inertia=0.2)
    x, u = astrobee.hover_state((0.1, 0, 0), (0.1, 0.2, 0.3), (0.3, 0.1)), np.r_[0.5, 0, 0, 0, 0, 0.1, 0.05, 0]
    rates = slice(astrobee.layout.n_coords, astrobee.nx)
    np.testing.assert_allclose(heavy.f(x, u)[rates], astrobee.f(x, u)[rates] / 1.2, rtol=1e-9, atol=1e-12)
    plant.set_payload(1.0)
    assert plant.total_mass() == pytest.approx(1.2 * astrobee.total_mass() + 1.0) and astrobee.payload == 0.0
    astrobee.set_payload(1.0)
    try:
        with pytest.raises(InputError, match="payload"):
            perturbed_robot(astrobee, 0.1)
    finally:
        astrobee.set_payload(0.0)
    with pytest.raises(InputError, match="faults.mismatch.mass"):
        ModelMismatch(mass=-1.5)


def test_scenario_faults_section_builds_the_plan_and_names_bad_fields():
    doc = Scenario.load().with_overrides(parts=1).to_dict()
    doc["faults"] = {"seed": 4, "solver": {"kind": "timeout", "steps": [3], "probability": 0.05},
                     "actuator": {"at": 12.0, "scale": 0.5, "inputs": ["force"]},
                     "mismatch": {"mass": 0.2, "inertia": -0.1, "payload_known": False},
                     "noise": {"position": 0.002}, "impulse": {"impulse": [0.1, 0, 0], "every": 20.0}}
    plan = Scenario.from_dict(doc).faults.plan()
    assert plan.seed == 4 and plan.solver == SolverFaults("timeout", (3,), 0.05)
    assert plan.actuator == ActuatorDegradation(12.0, 0.5, ("force",))
    assert plan.mismatch == ModelMismatch(0.2, -0.1, False) and plan.noise.std == {"position": 0.002}
    assert plan.impulse.every == 20.0 and plan.active
    assert set(plan.describe()) == {"solver", "actuator", "mismatch", "noise", "impulse"}
    for field, value in (("solver", {"kind": "segfault"}), ("actuator", {"scale": 1.5}),
                         ("mismatch", {"mass": -2}), ("noise", {"position": -1}), ("impulse", {"every": -3})):
        bad = dict(doc, faults={field: value})
        with pytest.raises(SceneError, match=f"faults.{field}"):
            Scenario.from_dict(bad)
    assert Scenario.load().faults is None and not FaultPlan().active
