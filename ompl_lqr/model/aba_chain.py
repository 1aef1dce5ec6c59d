"""Pinocchio's analytical ABA derivatives chained to a state of ours: both attitude forms map
their state to pinocchio's (q, v) differently (d(tangent of q)/dx, dv/dx), then share this."""
from __future__ import annotations

import numpy as np
import pinocchio as pin


def chained_aba_derivatives(robot, q, v, u, dq_dx: np.ndarray, dv_dx: np.ndarray):
    """(a, da/dx, da/du): pinocchio's acceleration a = ABA(q, v, u) and its derivatives with respect
    to our state x (through ``dq_dx``, ``dv_dx``) and the input."""
    da_dq, da_dv, da_dtau = pin.computeABADerivatives(robot.pin_model, robot.data, q, v, u)
    a = robot.data.ddq.copy()
    da_du = np.array(da_dtau)
    da_du = np.triu(da_du) + np.triu(da_du, 1).T  # pinocchio fills the upper triangle of M^-1
    return a, da_dq @ dq_dx + da_dv @ dv_dx, da_du
