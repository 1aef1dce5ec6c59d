import numpy as np
import pinocchio as pin
import pytest

from _planning_world import space as di_space
from ompl_lqr.errors import InputError
from ompl_lqr.model import rotations as rot
from ompl_lqr.model.batched import AffineBatch, LockedArmBase, batched_dynamics
from ompl_lqr.planning.space import LQRSpace


def _reduced_reference(model, x, u):
    """Pinocchio ABA on the reduced (arm-locked) free-flyer, mapped to our Euler state."""
    data = model.createData()
    eul, pdot, euldot = x[3:6], x[6:9], x[9:12]
    R, E = rot.rotation(eul), rot.rate_matrix(eul)
    q = np.concatenate([x[:3], pin.Quaternion(R).coeffs()])
    v = np.concatenate([R.T @ pdot, E @ euldot])
    a = pin.aba(model, data, q, v, u)
    er, ep = rot.rate_matrix_derivatives(eul)
    edot = er * euldot[0] + ep * euldot[1]
    out = np.empty(12)
    out[:6] = x[6:]
    out[6:9] = R @ (a[:3] + np.cross(v[3:], v[:3]))
    out[9:] = np.linalg.solve(E, a[3:] - edot @ euldot)
    return out


def _locked_arm_rows(astrobee, rng, m=20):
    """The locked-arm model, m random states (attitudes away from the singularity) and inputs, f_batch."""
    fm = LockedArmBase(astrobee, joints=[0.3, -0.2])
    X = rng.normal(size=(m, 12))
    X[:, 3:6] = rng.uniform(-1.2, 1.2, (m, 3))
    U = rng.normal(size=(m, 6))
    return fm, X, U, fm.f_batch(X, U)


def test_locked_arm_model_matches_pinocchio_reduced_model(astrobee, rng):
    fm, X, U, F = _locked_arm_rows(astrobee, rng)
    ref = np.array([_reduced_reference(fm.reduced_model, X[i], U[i]) for i in range(20)])
    np.testing.assert_allclose(F, ref, atol=1e-10)


def test_locked_arm_single_state_equals_the_batch(astrobee, rng):
    """f (one state, Python floats: the flights) and f_batch (rows of arrays) are the same formulas."""
    fm, X, U, F = _locked_arm_rows(astrobee, rng)
    for x, u, fx in zip(X, U, F):
        np.testing.assert_allclose(fm.f(x, u), fx, rtol=1e-13, atol=1e-13)


def test_locked_arm_at_rest_agrees_with_full_robot(astrobee, rng):
    """With zero velocities the full model's base acceleration under a force with joint torques
    that hold the arm still equals the locked model's (checked via the mass matrix)."""
    fm = LockedArmBase(astrobee, joints=[0.0, 0.0])
    x = astrobee.hover_state([0.1, 0.2, 0.3], [0.1, -0.2, 0.3])
    M = astrobee.mass_matrix(x)
    np.testing.assert_allclose(fm.M, M[:6, :6], atol=1e-10)


def test_affine_systems_are_detected():
    sp = di_space()
    assert isinstance(sp.dynamics, AffineBatch) and sp.is_fast
    X, U = np.random.default_rng(0).normal(size=(5, 4)), np.random.default_rng(1).normal(size=(5, 2))
    ref = np.array([sp.system.f(x, u) for x, u in zip(X, U)])
    np.testing.assert_allclose(sp.dynamics.f_batch(X, U), ref, atol=1e-12)
    assert batched_dynamics(sp.dynamics) is sp.dynamics


def test_cost_to_go_vectorised_matches_loop(rng):
    sp = di_space()
    nodes = sp.sample_uniform(rng, 50)
    target = sp.sample_uniform(rng)
    loc = sp.local(target)
    loop = [0.5 * (n - target) @ loc.S @ (n - target) for n in nodes]
    np.testing.assert_allclose(sp.cost_to_go(nodes, target), loop, rtol=1e-12)
    assert sp.local(target) is loc  # cached per sample


def test_robot_base_and_all_states(astrobee):
    lay = astrobee.layout
    lo, hi = -np.ones(12), np.ones(12)
    base = LQRSpace(astrobee, planned="base", bounds=(lo, hi), dt=0.2, steer_steps=5)
    assert base.nx == 12 and base.nu == 6 and base.is_fast
    st = base.steer(np.zeros(12), 0.1 * np.ones(12))
    assert np.all(np.isfinite(st.states))
    traj = base.to_trajectory(st.states, st.controls)
    assert traj.x.shape[1] == 16 and traj.kind == "planned"
    np.testing.assert_allclose(traj.x[:, lay.base_states], st.states)
    full = LQRSpace(astrobee, planned="all", bounds=(-np.ones(16), np.ones(16)), dt=0.2, steer_steps=2)
    assert full.nx == 16 and full.nu == 8
    assert np.all(np.isfinite(full.steer(np.zeros(16), 0.05 * np.ones(16)).states))


def test_bad_inputs_are_typed():
    with pytest.raises(InputError, match="bounds"):
        di_space(bounds=([0, 0, 0, 0], [0, 1, 1, 1]))
    with pytest.raises(InputError, match="planned"):
        di_space(planned="base")
    with pytest.raises(InputError, match="dt"):
        di_space(dt=-1)
    with pytest.raises(InputError, match="not an LQRSpace setting"):
        di_space().replace(foo=1)


def test_replace_shares_the_ompl_space():
    sp = di_space()
    other = sp.replace(dt=0.05, steer_steps=7)
    assert other.dt == 0.05 and other.steer_steps == 7 and sp.dt == 0.1
    assert other.ompl_space() is sp.ompl_space()
