"""Nonlinear MPC: formulations, solvers, warm start, fallbacks, compiled model."""
from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from ompl_lqr.control import make_controller
from ompl_lqr.control.nmpc import NonlinearMPC
from ompl_lqr.control.step_function import rk4_function
from ompl_lqr.control.ocp import OcpSpec, multiple_shooting, single_shooting
from ompl_lqr.control.reference import rest_to_rest_reference
from ompl_lqr.control.simulator import simulate
from ompl_lqr.errors import InputError
from ompl_lqr.model.system import DynamicsFunction
from ompl_lqr.scene.ellipsoid import EllipsoidSet, Motion
from _nmpc_world import KEEP, LIMITS, drag_dynamics, drag_plant, massive_dynamics


@pytest.fixture(scope="module")
def plant():
    return drag_plant()


@pytest.fixture(scope="module")
def reference(plant):
    """2 m along x in 5 s; the straight line runs through the keep-out below (centre 5 cm off it)."""
    ref = rest_to_rest_reference(plant, np.zeros(6), np.r_[2.0, 0, 0, 0, 0, 0], 5.0, dt=0.05)
    ref.meta["kind"] = "retimed"
    return ref



def controller(name, plant, **kw):
    opts = dict(dynamics=drag_dynamics(), keepouts=KEEP, limits=LIMITS, compiled=False, horizon=10)
    opts.update(kw)
    return make_controller(name, plant, **opts)


@pytest.mark.parametrize("name", ["nmpc", "nmpc-ms", "nmpc-rti"])
def test_tracks_reference_without_entering_keepout(name, plant, reference):
    ctrl = controller(name, plant)
    sim = simulate(plant, ctrl, reference, duration=6.0, substeps=4, keepouts=KEEP)
    assert sim.status.count("ok") == sim.steps
    assert sim.keepout_margin.min() >= 0.0                      # never inside the ellipsoid
    # the reference itself goes through the keep-out: the controller had to leave it
    assert KEEP.values(reference.x[:, :3]).min() < -0.5
    assert np.linalg.norm(sim.x[-1, :3] - [2.0, 0, 0]) < 0.02  # and it arrives
    assert sim.summary()["position_error_m"]["max"] < 0.35


def test_single_and_multiple_shooting_agree(plant, reference):
    """ipopt (SS, exact Hessian), PANOC (SS), SQP+HPIPM (MS) and ipopt (MS) on one problem with an
    active keep-out: the same optimal inputs."""
    x0 = np.r_[0.55, 0.0, 0.0, 0.4, 0.0, 0.0]       # just before the keep-out, moving at it
    plans = {}
    tight_ipopt = {"tol": 1e-9, "solver_options": {"ipopt.acceptable_iter": 0}}   # no "acceptable" stop
    for name, kw in [("nmpc-ipopt", tight_ipopt), ("nmpc", {"tol": 1e-8}), ("nmpc-ms", {}),
                     ("nmpc-ms-ipopt", tight_ipopt), ("nmpc-ms-fatrop", {"tol": 1e-9})]:
        ctrl = controller(name, plant, **kw)
        ctrl.reset(reference, x0)
        plans[name] = ctrl.solve(1.4, x0)
        assert ctrl.S.stats()["success"], name
    base = plans["nmpc-ipopt"]
    assert np.abs(base).max() > 0.1
    for name, plan in plans.items():
        np.testing.assert_allclose(plan, base, atol=1e-5, err_msg=name)


def test_robot_single_and_multiple_shooting_agree(astrobee):
    """The same check on the Astrobee + arm (16 states, 8 inputs, 5 keep-outs, interpreted model)."""
    from ompl_lqr.bench import mpc

    ref, keep = mpc.reference(astrobee), mpc.keepouts()
    x0 = mpc.start_state(astrobee, ref)
    plans = {}
    for name, kw in (("nmpc-ipopt", {"tol": 1e-9, "solver_options": {"ipopt.acceptable_iter": 0}}),
                     ("nmpc-ms", {})):
        ctrl = make_controller(name, astrobee, keepouts=keep, compiled=False, **kw)
        ctrl.reset(ref, x0)
        plans[name] = ctrl.solve(0.0, x0)
    np.testing.assert_allclose(plans["nmpc-ms"], plans["nmpc-ipopt"], atol=1e-4)
    lim = astrobee.limits
    assert np.all(plans["nmpc-ms"] >= lim.lower - 1e-6) and np.all(plans["nmpc-ms"] <= lim.upper + 1e-6)


def test_infeasible_step_falls_back_and_is_flagged(plant, reference):
    """A 1 m keep-out that jumps onto the robot at t = 2 s: with 1 N the robot cannot get out of
    the way within the 1 s horizon, so every problem that sees the jump is infeasible. The controller
    flies the shifted previous plan, then LQR, flags every such step, and the run goes on."""
    jump = Motion(np.array([0.0, 1.99, 2.0, 3.0, 3.01]),
                  np.array([[0, 9, 0], [0, 9, 0], [-0.36, 0, 0], [-0.36, 0, 0], [0, 9, 0]], float))
    keep = EllipsoidSet.from_semi_axes([[1.0, 0.0, 0.0]], [1.0, 1.0, 1.0], motions=[jump])
    ctrl = controller("nmpc-ms", plant, keepouts=keep)
    sim = simulate(plant, ctrl, reference, duration=5.0, substeps=4)
    assert sim.steps == 50
    bad = sim.flagged_steps()
    assert bad.size >= 10 and bad.min() >= 9          # before the jump is in sight everything solves
    assert all(sim.status[k] == "fallback" for k in bad)
    flags = [f for k in bad for f in sim.flags[k]]
    assert "solver_failed" in flags and "shifted_plan" in flags and "lqr" in flags
    # the first fallback flies stage 1 of the last accepted plan
    k = bad.min()
    assert sim.status[k - 1] == "ok"
    assert sim.status[-1] == "ok"                      # recovers once the obstacle has gone
    assert np.all(np.isfinite(sim.u)) and np.abs(sim.x[-1, :3] - [2.0, 0, 0]).max() < 0.2


def test_time_limit_gives_timeout_status(plant, reference):
    ctrl = controller("nmpc-ms", plant, max_time=1e-7)
    ctrl.reset(reference, np.zeros(6))
    u, info = ctrl.step(0.0, np.zeros(6))
    assert info.status == "timeout" and "lqr" in info.flags
    assert np.all(np.isfinite(u)) and LIMITS.contains(u)


def test_wall_clock_guard_inside_the_solver_returns_its_iterate_or_the_fallback(plant, reference):
    """ipopt stopped by its own max_wall_time (the real-time guard): the step is a flagged
    "timeout" that still flies a bounded input: the iterate if it meets the constraints, else the
    fallback; a solver that finishes inside the guard is not flagged."""
    ctrl = controller("nmpc-ipopt", plant, max_time=1e-4)
    ctrl.reset(reference, np.zeros(6))
    u, info = ctrl.step(0.0, np.zeros(6))
    assert info.status == "timeout" and "time_guard" in info.flags and "WallTime" in info.message
    assert ("best_iterate" in info.flags) != any(f in info.flags for f in ("shifted_plan", "lqr"))
    assert np.all(np.isfinite(u)) and LIMITS.contains(u)
    relaxed = controller("nmpc-ipopt", plant, max_time=30.0)
    relaxed.reset(reference, np.zeros(6))
    _, info = relaxed.step(0.0, np.zeros(6))
    assert info.status == "ok" and "time_guard" not in info.flags


def test_warm_start_is_the_shifted_solution(plant, reference):
    ctrl = controller("nmpc-ms", plant)
    x0 = np.zeros(6)
    ctrl.reset(reference, x0)
    u, info = ctrl.step(0.0, x0)
    # the plan it reports (what the simulator flies when a later step misses its deadline)
    np.testing.assert_array_equal(info.planned_inputs, np.clip(ctrl.plan, LIMITS.lower, LIMITS.upper))
    np.testing.assert_array_equal(info.planned_inputs[0], u)
    w = ctrl.w.copy()
    guess = ctrl.initial_guess(x0, *ctrl.parameter(0.1, x0)[1:])
    nlp = ctrl.nlp
    # loop reference of the shift: stage k of the guess is stage k+1 of the solution, the last repeats
    for k in range(nlp.spec.N):
        np.testing.assert_array_equal(guess[nlp.u_index[k]], w[nlp.u_index[min(k + 1, nlp.spec.N - 1)]])
    for k in range(1, nlp.spec.N + 1):
        np.testing.assert_array_equal(guess[nlp.x_index[k]], w[nlp.x_index[min(k + 1, nlp.spec.N)]])
    np.testing.assert_array_equal(guess[nlp.x_index[0]], x0)
    assert info.iterations >= 1 and info.predicted_states.shape == (11, 6)


def test_formulations_have_the_same_cost_and_constraints():
    """Single and multiple shooting evaluate the same objective and keep-outs at a feasible point."""
    F = rk4_function(drag_dynamics(), 0.1)
    spec = OcpSpec(F, 4, np.eye(6), 0.1 * np.eye(3), 2 * np.eye(6), -np.ones(3), np.ones(3),
                   shapes=KEEP.P)
    ss, ms = single_shooting(spec), multiple_shooting(spec)
    rng = np.random.default_rng(3)
    x0, U = rng.normal(size=6), rng.normal(size=(4, 3)) * 0.5
    xs = [x0]
    for u in U:
        xs.append(np.asarray(F(xs[-1], u)).ravel())
    p = spec.parameter(x0, rng.normal(size=(5, 6)), rng.normal(size=(4, 3)), rng.normal(size=(4, 1, 3)))
    w_ms = np.zeros(ms.n_var)
    w_ms[ms.x_index.ravel()] = np.ravel(xs)
    w_ms[ms.u_index.ravel()] = U.ravel()
    fg = {k: ca.Function(k, [n.nlp["x"], n.nlp["p"]], [n.nlp["f"], n.nlp["g"]]) for k, n in (("ss", ss), ("ms", ms))}
    f_ss, g_ss = fg["ss"](U.ravel(), p)
    f_ms, g_ms = fg["ms"](w_ms, p)
    assert float(f_ss) == pytest.approx(float(f_ms), rel=1e-12)
    np.testing.assert_allclose(np.asarray(g_ss).ravel()[ss.keepout_rows.ravel()],
                               np.asarray(g_ms).ravel()[ms.keepout_rows.ravel()], rtol=1e-12)
    # the keep-out rows are the paper's (p - c)' P (p - c), checked against the EllipsoidSet
    centers = p[-21:-9].reshape(4, 1, 3)
    moved = EllipsoidSet(centers[0], KEEP.P)
    assert np.asarray(g_ss).ravel()[0] == pytest.approx(moved.values(xs[1][:3]) + 1.0, rel=1e-12)
    # the shapes are parameters: another shape in p changes the rows without a new NLP
    other = EllipsoidSet.from_semi_axes(centers[0], [[0.5, 0.2, 0.4]])
    p2 = spec.parameter(x0, rng.normal(size=(5, 6)), rng.normal(size=(4, 3)), centers, other.P)
    assert float(fg["ss"](U.ravel(), p2)[1][0]) == pytest.approx(other.values(xs[1][:3]) + 1.0, rel=1e-12)
    assert np.abs(np.asarray(g_ms).ravel()[ms.gap_rows.ravel()]).max() < 1e-12


@pytest.mark.compiler
def test_compiled_and_interpreted_agree(plant, reference, tmp_path):
    x0 = np.r_[0.55, 0.0, 0.0, 0.4, 0.0, 0.0]
    for name in ("nmpc", "nmpc-ms"):
        plans = []
        for compiled in (False, True):
            # tight tolerance: a loose PANOC stop depends on last-bit differences of the arithmetic
            ctrl = controller(name, plant, compiled=compiled, cache_dir=tmp_path, tol=1e-9)
            assert ctrl.compiled is compiled
            ctrl.reset(reference, x0)
            plans.append(ctrl.solve(1.4, x0))
        np.testing.assert_allclose(plans[1], plans[0], atol=1e-7, rtol=0)


def test_bad_settings_are_typed_errors(plant):
    with pytest.raises(InputError, match="horizon"):
        controller("nmpc", plant, horizon=0)
    with pytest.raises(InputError, match="solver"):
        controller("nmpc", plant, solver="sqp")            # HPIPM needs multiple shooting
    with pytest.raises(InputError, match="system"):
        NonlinearMPC(DynamicsFunction(lambda x, u: x, 2, 1), keepouts=None)   # no CasADi dynamics
    with pytest.raises(InputError, match="max_time"):
        controller("nmpc", plant, max_time=-1.0)
    ctrl = controller("nmpc", plant)
    with pytest.raises(InputError, match="reset"):
        ctrl.step(0.0, np.zeros(6))


@pytest.fixture(scope="module")
def alpaqa_cache(tmp_path_factory):
    return tmp_path_factory.mktemp("alpaqa")


@pytest.mark.compiler
def test_alpaqa_panoc_solves_like_ipopt_and_tracks(plant, reference, alpaqa_cache):
    """The alpaqa package's compiled problem (box U, keep-outs in the ALM, scaled variables): the
    same optimal inputs as ipopt, a new terminal weight reuses the compiled problem, and a closed
    loop never enters the keep-out."""
    x0 = np.r_[0.55, 0.0, 0.0, 0.4, 0.0, 0.0]
    ipopt = controller("nmpc-ipopt", plant, tol=1e-10, solver_options={"ipopt.acceptable_iter": 0})
    ipopt.reset(reference, x0)
    base = ipopt.solve(1.4, x0)
    panoc = controller("nmpc", plant, compiled="auto", cache_dir=alpaqa_cache, tol=1e-8,
                       solver_options={"panoc": {"max_iter": 2000}, "alm": {"max_iter": 50}})
    assert panoc.solver == "alpaqa" and panoc.compiled
    panoc.reset(reference, x0)
    np.testing.assert_allclose(panoc.solve(1.4, x0), base, atol=1e-5)
    # another terminal weight is a parameter: the same compiled problem, a different solution
    heavy = panoc.S.with_terminal_weight(50 * panoc.S.P_N.reshape(6, 6))
    assert heavy.problem is panoc.S.problem
    res = heavy(x0=panoc.last_solution, p=panoc.parameter(1.4, x0)[0], lam_g0=np.zeros(panoc.nlp.n_con))
    assert heavy.stats()["success"] and np.abs(res["x"] - panoc.last_solution).max() > 1e-3
    fast = controller("nmpc", plant, compiled="auto", cache_dir=alpaqa_cache)
    sim = simulate(plant, fast, reference, duration=6.0, substeps=4, keepouts=KEEP)
    assert sim.status.count("ok") == sim.steps and sim.keepout_margin.min() >= 0.0
    assert np.linalg.norm(sim.x[-1, :3] - [2.0, 0, 0]) < 0.02


def test_set_keepouts_swaps_obstacles_without_rebuilding(plant, reference):
    """Moved / reshaped keep-outs in preallocated slots (dummy-padded): the solver object stays and the
    solution equals a controller built for the new keep-outs; more keep-outs than slots rebuild once."""
    x0 = np.r_[0.55, 0.0, 0.0, 0.4, 0.0, 0.0]
    moved = EllipsoidSet.from_semi_axes([[1.0, -0.05, 0.05]], [0.35, 0.25, 0.3])
    ctrl = controller("nmpc-ms", plant, keepouts=KEEP, max_keepouts=3, tol=1e-9)
    ctrl.reset(reference, x0)
    S = ctrl.S
    before = ctrl.solve(1.4, x0)
    ctrl.set_keepouts(moved)
    after = ctrl.solve(1.4, x0)
    assert ctrl.S is S and ctrl.nlp.spec.n_obstacles == 3
    fresh = controller("nmpc-ms", plant, keepouts=moved, tol=1e-9)
    fresh.reset(reference, x0)
    np.testing.assert_allclose(after, fresh.solve(1.4, x0), atol=1e-5)
    assert np.abs(after - before).max() > 1e-3                 # the new obstacle mattered
    ctrl.set_keepouts(None)                                      # all slots dummies: plain tracking
    free = controller("nmpc-ms", plant, keepouts=None, tol=1e-9)
    free.reset(reference, x0)
    np.testing.assert_allclose(ctrl.solve(1.4, x0), free.solve(1.4, x0), atol=1e-5)
    four = EllipsoidSet.from_semi_axes(np.array([[1.0, 0.05, 0.0]] * 4) + np.arange(4)[:, None] * [0, 0, 2.0],
                                       [[0.3, 0.3, 0.3]] * 4)
    ctrl.set_keepouts(four)
    assert ctrl.S is not S and ctrl.keepout_slots == 4
    np.testing.assert_allclose(ctrl.solve(1.4, x0), before, atol=1e-5)   # the extra three are far away


def test_direct_rti_equals_sqpmethod_rti(plant, reference):
    """The hand-written real-time iteration (one linearisation, one HPIPM QP) flies the same inputs
    as sqpmethod with max_iter=1 over a closed loop past the keep-out."""
    logs = [simulate(plant, controller("nmpc-rti", plant, solver=s), reference, duration=3.0, substeps=2,
                     keepouts=KEEP) for s in ("rti", "rti-sqpmethod")]
    assert all(set(log.status) == {"ok"} for log in logs)
    np.testing.assert_allclose(logs[0].u, logs[1].u, atol=1e-7)
    assert logs[0].keepout_margin.min() >= 0.0


@pytest.mark.parametrize("compiled", [False, pytest.param(True, marks=pytest.mark.compiler)])
def test_rti_linearization_matches_the_nlp_derivatives(compiled, plant, reference, tmp_path):
    """The hand-assembled (g, J, grad f) of RtiSolver (mapped step Jacobians, keep-outs and cost
    gradient written out, J gathered by an index map) equals CasADi's AD of the NLP at random points,
    for the interpreted and the compiled step (jac_F from the library)."""
    rng = np.random.default_rng(3)
    ctrl = controller("nmpc-rti", plant, compiled=compiled, cache_dir=tmp_path)
    assert ctrl.compiled is compiled
    ctrl.reset(reference, np.zeros(6))
    nlp = ctrl.nlp
    w_sym, p_sym = nlp.nlp["x"], nlp.nlp["p"]
    ref = ca.Function("ref", [w_sym, p_sym], [nlp.nlp["g"], ca.jacobian(nlp.nlp["g"], w_sym),
                                              ca.gradient(nlp.nlp["f"], w_sym)])
    p, _, _ = ctrl.parameter(1.0, rng.normal(size=6))
    for _ in range(3):
        w = rng.normal(size=nlp.n_var)
        got, want = ctrl.S.linearize(w, p), ref(w, p)
        assert got[1].sparsity() == want[1].sparsity()          # the QP's structure is the NLP's
        for a, b in zip(got, want):
            np.testing.assert_allclose(a.full(), b.full(), atol=1e-10, rtol=1e-10)


@pytest.mark.compiler

def test_rti_with_a_compiled_step_equals_sqpmethod_rti(plant, reference, tmp_path):
    logs = [simulate(plant, controller("nmpc-rti", plant, solver=s, compiled=True, cache_dir=tmp_path), reference,
                     duration=2.0, substeps=2, keepouts=KEEP) for s in ("rti", "rti-sqpmethod")]
    assert all(set(log.status) == {"ok"} for log in logs)
    np.testing.assert_allclose(logs[0].u, logs[1].u, atol=1e-7)


def test_failed_alpaqa_compile_falls_back_to_the_plugin(plant, reference, monkeypatch):
    from ompl_lqr.control import panoc

    def broken(*args, **kwargs):
        raise OSError("cmake: not found")

    monkeypatch.setattr(panoc, "compile_problem", broken)
    monkeypatch.setattr("ompl_lqr.control.nmpc_solvers._alpaqa_usable", lambda compiled: True)
    ctrl = controller("nmpc", plant, compiled="auto")
    assert ctrl.solver == "alpaqa"
    ctrl.reset(reference, np.zeros(6))
    assert ctrl.solver == "alpaqa-plugin"
    u, info = ctrl.step(0.0, np.zeros(6))
    assert info.status == "ok" and np.all(np.isfinite(u))


# ---------------------------------------------------------------------------- payload as a parameter
def baked(mass: float) -> ca.Function:
    x, u = ca.SX.sym("x", 6), ca.SX.sym("u", 3)
    return ca.Function("f", [x, u], [massive_dynamics()(x, u, mass)])


@pytest.mark.compiler
def test_payload_parameter_matches_baked_in_payload_without_recompiling(plant, reference, alpaqa_cache):
    """One compiled PANOC problem with the payload a parameter: the same optimal inputs as a problem
    with the mass built in, for two payloads, and switching keeps the compiled problem and solver."""
    x0 = np.r_[0.55, 0.0, 0.0, 0.4, 0.0, 0.0]
    tight = dict(compiled="auto", cache_dir=alpaqa_cache, tol=1e-9,
                 solver_options={"panoc": {"max_iter": 3000}, "alm": {"max_iter": 50}})
    shared = controller("nmpc", plant, dynamics=massive_dynamics(), **tight)
    assert shared.payload_is_parameter and shared.solver == "alpaqa"
    problems = set()
    for mass in (0.0, 1.0):
        shared.set_payload(mass)
        shared.reset(reference, x0)
        problems.add(id(shared.S.problem))
        got = shared.solve(1.4, x0)
        fixed = controller("nmpc", plant, dynamics=baked(mass), **tight)
        assert not fixed.payload_is_parameter
        fixed.reset(reference, x0)
        np.testing.assert_allclose(got, fixed.solve(1.4, x0), atol=1e-6)
        if mass == 0.0:
            light = got
    assert len(problems) == 1 and shared.backend.compiled_problem is not None           # one compiled problem, reused
    assert np.abs(got - light).max() > 1e-3                             # the payload mattered
    with pytest.raises(InputError, match="payload"):
        shared.set_payload(-1.0)
    with pytest.raises(InputError, match="payload"):
        controller("nmpc-ms", plant).set_payload(1.0)


def test_weights_are_parameters_of_the_panoc_cost(plant):
    """The symbolic-weight cost of the single-shooting problem (the one alpaqa compiles) equals the
    cost with the weights built in: new weights need no new compiled problem."""
    rng = np.random.default_rng(4)
    F = rk4_function(drag_dynamics(), 0.1)
    N = 4
    for scale in (1.0, 7.0):
        Q, R = scale * np.diag([1, 2, 3, 0.1, 0.2, 0.3]), np.diag([0.5, 1.0, 2.0]) / scale
        P_N = rng.normal(size=(6, 6))
        P_N = P_N @ P_N.T
        nlp = single_shooting(OcpSpec(F, N, Q, R, P_N, -np.ones(3), np.ones(3)))
        f, weights = nlp.terminal_cost
        fun = ca.Function("J", [nlp.nlp["x"], nlp.nlp["p"], weights], [f, nlp.nlp["f"]])
        p = nlp.spec.parameter(rng.normal(size=6), rng.normal(size=(N + 1, 6)), rng.normal(size=(N, 3)),
                               np.zeros((N, 0, 3)))
        symbolic, built_in = fun(rng.normal(size=3 * N), p, nlp.spec.weight_vector())
        assert float(symbolic) == pytest.approx(float(built_in), rel=1e-12)


def test_controller_pool_shares_a_payload_parameter_controller(monkeypatch, astrobee):
    """ControllerPool builds one controller for every payload when its payload is a parameter
    (it reads robot.payload at reset), and one per payload otherwise."""
    import ompl_lqr.control as control
    from ompl_lqr.mission.legs import ControllerPool
    from ompl_lqr.mission.scenario import Scenario

    built = []

    class Fake:
        def __init__(self, shared):
            self.payload_is_parameter = shared

        def set_keepouts(self, keepouts):
            pass

    def fake_make(name, robot, dt, **options):
        built.append((name, robot.payload))
        return Fake(name == "shared")

    monkeypatch.setattr(control, "make_controller", fake_make)
    sc = Scenario.load()
    keep = sc.initial_keepouts()
    pool = ControllerPool(max_keepouts=3)
    try:
        for name in ("shared", "baked"):
            settings = sc.controller.model_copy(update={"name": name})
            astrobee.set_payload(0.0)
            light, _ = pool.get(astrobee, keep, settings)
            astrobee.set_payload(1.0)
            heavy, reused = pool.get(astrobee, keep, settings)
            assert (heavy is light) == reused == (name == "shared")
    finally:
        astrobee.set_payload(0.0)
    assert built == [("shared", 0.0), ("baked", 0.0), ("baked", 1.0)]


def test_a_chart_built_into_the_model_refuses_a_re_centred_robot():
    """An so3 robot re-centred after the controller was built (a mission's next leg): an NMPC whose
    model has the chart built in (IPOPT) raises ModelError at reset instead of flying a stale chart."""
    from ompl_lqr.errors import ModelError
    from ompl_lqr.model import RobotModel, so3

    robot = RobotModel.load("astrobee_arm", attitude="so3")
    start, goal = robot.hover_state([0, 0, 0]), robot.hover_state([0.3, 0, 0])
    ref = rest_to_rest_reference(robot, start, goal, 3.0, dt=0.1)
    ctrl = make_controller("nmpc-ipopt", robot, compiled=False, horizon=3)
    assert not ctrl.chart_is_parameter
    ctrl.reset(ref, start)                                     # the chart it was built in
    robot.set_chart_centre(so3.exp3(np.array([0.0, 0.4, 0.0])))
    with pytest.raises(ModelError, match="chart centre moved"):
        ctrl.reset(ref, start)


def test_controller_pool_shares_a_chart_parameter_controller(monkeypatch):
    """ControllerPool keys an so3 robot's controllers by chart centre unless the chart is a
    parameter of the controller's model (the PANOC nmpc: one controller for every leg's chart)."""
    import ompl_lqr.control as control
    from ompl_lqr.mission.legs import ControllerPool
    from ompl_lqr.mission.scenario import Scenario
    from ompl_lqr.model import RobotModel, so3

    built = []

    class Fake:
        def __init__(self, shared):
            self.payload_is_parameter = self.chart_is_parameter = shared

        def set_keepouts(self, keepouts):
            pass

    def fake_make(name, robot, dt, **options):
        built.append((name, round(float(robot.chart_centre[0, 0]), 6)))
        return Fake(name == "shared")

    monkeypatch.setattr(control, "make_controller", fake_make)
    robot = RobotModel.load("astrobee_arm", attitude="so3")
    sc = Scenario.load("reach_up_assembly")
    keep, pool = sc.initial_keepouts(), ControllerPool(max_keepouts=3)
    for name in ("shared", "baked"):
        settings = sc.controller.model_copy(update={"name": name})
        robot.set_chart_centre(np.eye(3))
        first, _ = pool.get(robot, keep, settings)
        robot.set_chart_centre(so3.exp3(np.array([0.0, np.pi / 2, 0.0])))
        second, reused = pool.get(robot, keep, settings)
        assert (second is first) == reused == (name == "shared")
        robot.set_chart_centre(np.eye(3))
        assert pool.get(robot, keep, settings) == (first, True)
    euler = RobotModel.load("astrobee_arm")               # an Euler robot never gets an so3 model
    assert pool.get(euler, keep, sc.controller.model_copy(update={"name": "shared"}))[1] is False
    assert built == [("shared", 1.0), ("baked", 1.0), ("baked", 0.0), ("shared", 1.0)]
