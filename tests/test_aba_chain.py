"""The chained ABA derivatives against pinocchio's ABA and central differences along a chain."""
import numpy as np
import pinocchio as pin

from ompl_lqr.model.aba_chain import chained_aba_derivatives


def test_chain_matches_pinocchio_and_finite_differences(astrobee, rng):
    """A chain dx -> (tangent of q, v) = (T dx, W dx): da/dx = da/dq T + da/dv W; da/du = M^-1."""
    model, data = astrobee.pin_model, astrobee.pin_model.createData()
    q = pin.randomConfiguration(model, -np.ones(model.nq), np.ones(model.nq))
    v, u = rng.normal(size=model.nv), rng.normal(size=model.nv)
    T, W = rng.normal(size=(model.nv, 3)), rng.normal(size=(model.nv, 3))
    a, da_dx, da_du = chained_aba_derivatives(astrobee, q, v, u, T, W)
    assert np.allclose(a, pin.aba(model, data, q, v, u), atol=1e-12)
    M = pin.crba(model, data, q)
    M = np.triu(M) + np.triu(M, 1).T
    assert np.allclose(da_du, np.linalg.inv(M), atol=1e-9)
    h = 1e-6
    for i in range(3):
        up = pin.aba(model, data, pin.integrate(model, q, h * T[:, i]), v + h * W[:, i], u).copy()
        dn = pin.aba(model, data, pin.integrate(model, q, -h * T[:, i]), v - h * W[:, i], u).copy()
        assert np.allclose((up - dn) / (2 * h), da_dx[:, i], atol=1e-6)
