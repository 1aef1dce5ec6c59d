"""LTV-MPC on OSQP: the QP against dense KKT solves, tracking, keep-outs, bounds, failures."""
from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp

from ompl_lqr.control import TrackingWeights, available_controllers, make_controller
from ompl_lqr.control.ltv_mpc import LTVMPC
from ompl_lqr.control.reference import rest_to_rest_reference
from ompl_lqr.control.simulator import simulate
from ompl_lqr.errors import InputError
from ompl_lqr.model.examples import planar_rigid_body
from ompl_lqr.model.limits import ActuatorLimits
from ompl_lqr.scene.ellipsoid import EllipsoidSet

TIGHT = {"eps_abs": 1e-10, "eps_rel": 1e-10, "polishing": True, "max_iter": 20000}


@pytest.fixture(scope="module")
def robot_reference(astrobee):
    goal = astrobee.hover_state((0.6, 0.3, 0.1), (0.0, 0.0, 0.3), (0.5, 0.0))
    return rest_to_rest_reference(astrobee, astrobee.hover_state(), goal, 8.0, 0.1)


def _kkt_solve(P_upper, A, l, u, active):
    """Equality-constrained QP min 1/2 z'Pz s.t. A_i z = b_i (i in active): dense KKT solve."""
    P = (P_upper + sp.triu(P_upper, 1).T).toarray()
    A = A.toarray()
    Ae = A[active]
    b = np.where(np.isclose(l[active], u[active]), l[active], 0.0)
    return Ae, b, P


def _kkt(P, Ae, b):
    n, m = P.shape[0], Ae.shape[0]
    K = np.block([[P, Ae.T], [Ae, np.zeros((m, m))]])
    return np.linalg.solve(K, np.concatenate([np.zeros(n), b]))[:n]


def _planar_problem():
    sys = planar_rigid_body()
    ref = rest_to_rest_reference(sys, np.zeros(6), np.r_[0.5, 0.2, 0.4, 0, 0, 0], 5.0, 0.1)
    return sys, ref


def test_qp_matches_dense_kkt_when_only_equalities():
    sys, ref = _planar_problem()
    ctrl = make_controller("ltv-mpc", sys, limits=None, osqp=TIGHT, horizon=8)
    ctrl.reset(ref, ref.x[0])
    x = ref.x[12] + np.r_[0.05, -0.02, 0.03, 0.01, 0, 0]
    P, q, A, l, u = ctrl.qp(ref.t[12], x)
    eq = np.flatnonzero(np.isclose(l, u))
    assert eq.size == A.shape[0] - ctrl.layout.N * sys.nu   # inputs rows are the (infinite) bounds
    Ae, b, Pd = _kkt_solve(P, A, l, u, eq)
    z_ref = _kkt(Pd, Ae, l[eq])
    ctrl.step(ref.t[12], x)
    z = ctrl._plan[0]
    assert np.abs(z - z_ref).max() < 1e-5


def test_qp_matches_dense_kkt_on_its_active_set():
    """With bounds active: fix OSQP's active set as equalities and solve the KKT system densely."""
    sys, ref = _planar_problem()
    limits = ActuatorLimits.symmetric([0.2, 0.2], [0.05])
    ctrl = make_controller("ltv-mpc", sys, limits=limits, osqp=TIGHT, horizon=8)
    ctrl.reset(ref, ref.x[0])
    x = ref.x[10] + np.r_[0.3, -0.2, 0.2, 0, 0, 0]
    P, q, A, l, u = ctrl.qp(ref.t[10], x)
    _, info = ctrl.step(ref.t[10], x)
    z, y, _ = ctrl._plan
    Ad = A.toarray()
    at_lower = np.isclose(Ad @ z, l, atol=1e-7)
    at_upper = np.isclose(Ad @ z, u, atol=1e-7)
    active = np.flatnonzero(at_lower | at_upper)
    n_bounds = np.count_nonzero((at_lower | at_upper) & ~np.isclose(l, u))
    assert n_bounds >= 3                                     # the test exercises the bounds
    target = np.where(at_lower, l, u)[active]
    z_ref = _kkt((P + sp.triu(P, 1).T).toarray(), Ad[active], target)
    assert np.abs(z - z_ref).max() < 1e-5
    assert np.all(Ad @ z >= l - 1e-7) and np.all(Ad @ z <= u + 1e-7)


def test_tracks_robot_reference_and_respects_bounds(astrobee, robot_reference):
    ctrl = make_controller("ltv-mpc", astrobee)
    x0 = robot_reference.x[0].copy()
    x0[:3] += [0.3, -0.2, 0.1]
    log = simulate(astrobee, ctrl, robot_reference, x0, duration=12.0, saturate=False)
    err = log.tracking_error()
    assert err[80:].max() < 0.01 and err[-1] < 2e-3
    assert set(log.status) == {"ok"}
    assert astrobee.limits.contains(log.u, tol=1e-3)          # OSQP's tolerance, no simulator clipping
    assert np.abs(log.u[:5, :3]).max() > 1.49                 # the force bounds were active at the start


def test_keepout_near_the_path_is_avoided(astrobee, robot_reference):
    """The reference cuts 3 cm into an ellipsoid: LQR follows it in, the MPC's linearised
    half-spaces take the robot around it."""
    p_mid = robot_reference.x[40, :3]
    normal = np.cross(robot_reference.x[41, :3] - robot_reference.x[39, :3], [0, 0, 1.0])
    normal /= np.linalg.norm(normal)
    radius = 0.15
    keep = EllipsoidSet.from_semi_axes([p_mid + normal * (radius - 0.03)], [radius, radius, radius])
    lqr = simulate(astrobee, make_controller("lqr", astrobee), robot_reference, duration=9.0, keepouts=keep)
    mpc = simulate(astrobee, make_controller("ltv-mpc", astrobee, keepouts=keep), robot_reference,
                   duration=9.0, keepouts=keep)
    assert lqr.keepout_margin.min() < -0.2                    # the scenario is a real test
    assert mpc.keepout_margin.min() >= 0.0
    assert np.nanmin(mpc.constraints["min_keepout"]) < 0.05  # the constraint was active
    assert set(mpc.status) == {"ok"} and mpc.tracking_error()[-1] < 5e-3
    assert 0.01 < mpc.tracking_error().max() < 0.08           # it detoured, then came back


def test_start_inside_a_keepout_is_flagged_and_the_run_continues(astrobee, robot_reference):
    centre = robot_reference.x[0, :3] + [0.02, 0.0, 0.0]
    keep = EllipsoidSet.from_semi_axes([centre], [0.1, 0.1, 0.1])
    ctrl = make_controller("ltv-mpc", astrobee, keepouts=keep, osqp={"max_iter": 400})
    log = simulate(astrobee, ctrl, robot_reference, duration=3.0, keepouts=keep)
    assert log.steps == 30 and np.all(np.isfinite(log.x))
    assert log.keepout_margin[0] < 0
    assert log.status[0] in ("fallback", "timeout")
    assert any(f.startswith("qp_") for f in log.flags[0]) and "OSQP" in log.messages[0]
    assert log.status[-1] == "ok"                             # it recovers once outside


def test_solver_is_set_up_once_and_reused(astrobee, robot_reference):
    ctrl = make_controller("ltv-mpc", astrobee, horizon=5)
    ctrl.reset(robot_reference, robot_reference.x[0])
    solver = ctrl.solver
    short = rest_to_rest_reference(astrobee, astrobee.hover_state(), astrobee.hover_state((0.1, 0, 0)), 3.0, 0.1)
    ctrl.reset(short, short.x[0])
    assert ctrl.solver is solver
    u, info = ctrl.step(0.0, short.x[0])
    assert info.status == "ok" and set(info.timings) == {"prepare", "qp"}


def test_registry_and_settings_errors(astrobee):
    assert {"lqr", "ltv-mpc"} <= set(available_controllers())
    with pytest.raises(InputError, match="available: .*lqr.*ltv-mpc"):
        make_controller("no-such-controller", astrobee)
    with pytest.raises(InputError, match="horizon"):
        make_controller("ltv-mpc", astrobee, horizon=0)
    with pytest.raises(InputError, match="weights"):
        make_controller("ltv-mpc", astrobee, weights=TrackingWeights(np.eye(3), np.eye(3)))
    assert isinstance(make_controller("ltv-mpc", astrobee), LTVMPC)


def test_soft_keepouts_keep_the_qp_feasible_and_cost_nothing_when_not_needed(astrobee, robot_reference):
    """A keep-out straight ahead on the reference, too close to leave with the force bounds: hard
    half-spaces (slack_max=0) make the QP infeasible, the capped L1 slack solves it (slack > 0);
    where the hard QP is feasible the slack stays zero and the solution equals the hard one."""
    x = robot_reference.x[30]
    centre = robot_reference.x[32, :3]
    keep = EllipsoidSet.from_semi_axes([centre], [0.1, 0.1, 0.1])
    hard = make_controller("ltv-mpc", astrobee, keepouts=keep, slack_max=0.0, osqp={"max_iter": 2000})
    soft = make_controller("ltv-mpc", astrobee, keepouts=keep, slack_max=np.inf)
    for c in (hard, soft):
        c.reset(robot_reference, robot_reference.x[0])
    _, info_hard = hard.step(robot_reference.t[30], x)
    _, info_soft = soft.step(robot_reference.t[30], x)
    assert info_hard.status != "ok"
    assert info_soft.status == "ok" and info_soft.constraints["max_slack"] > 1e-3
    # an obstacle the reference cuts 2 cm into, avoidable: same inputs with and without slack, slack zero
    normal = np.cross(robot_reference.x[36, :3] - robot_reference.x[34, :3], [0, 0, 1.0])
    normal /= np.linalg.norm(normal)
    far = EllipsoidSet.from_semi_axes([robot_reference.x[35, :3] + normal * 0.13], [0.15, 0.15, 0.15])
    a = make_controller("ltv-mpc", astrobee, keepouts=far, slack_max=0.0, osqp=TIGHT)
    b = make_controller("ltv-mpc", astrobee, keepouts=far, osqp=TIGHT)
    for c in (a, b):
        c.reset(robot_reference, robot_reference.x[0])
    x = robot_reference.x[22]
    ua, ia = a.step(robot_reference.t[22], x)
    ub, ib = b.step(robot_reference.t[22], x)
    assert ia.status == ib.status == "ok"
    assert abs(ib.constraints["max_slack"]) < 1e-7 and np.abs(ua - ub).max() < 1e-6
    assert ib.constraints["min_keepout"] < 0.05               # the keep-out row was active
    with pytest.raises(InputError, match="slack_penalty"):
        make_controller("ltv-mpc", astrobee, slack_penalty=0.0)
