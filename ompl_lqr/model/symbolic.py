"""Symbolic (CasADi SX) dynamics of the free-flyer + arm, built from the robot's pinocchio model.

The PyPI ``pin`` wheel has no ``pinocchio.casadi``, so the multibody dynamics are rebuilt here from the
numeric model that :class:`~ompl_lqr.model.robot.RobotModel` loaded from the URDF: kinematic tree,
joint placements, joint axes, spatial inertias and gravity are read from ``pinocchio.Model``, then

* RNEA (recursive Newton-Euler, pinocchio's local-frame convention, motions ``[linear, angular]``)
  gives ``tau = M(q) a + b(q, v)``; ``M`` is its exact Jacobian in ``a`` (RNEA is linear in ``a``),
* a symbolic LDL' solve gives the free-flyer's body-frame acceleration and the joint accelerations,
* the result is mapped to our state exactly as ``RobotModel._f`` does (see :mod:`.layout`):
  ``p_ddot = R (a_lin + omega x v_lin)``, ``eta_ddot = E^-1 (alpha - E_dot eta_dot)``; in the so3
  attitude form (:mod:`.so3_dynamics`) ``R = C exp(phi)``, ``phi_dot = Jr(phi)^-1 omega``,
  ``omega_dot = alpha`` (the chart centre C a constant of the functions).

The end-effector payload (``RobotModel.set_payload``: a point mass at the end-effector frame offset,
added to its parent joint's inertia) is a symbolic parameter of :attr:`SymbolicModel.f_payload`;
every other function has it fixed at :attr:`SymbolicModel.payload` (:meth:`SymbolicModel.with_payload`
gives a model with another one without rebuilding the dynamics).

Measured on the shipped robots (16 states, 8 inputs; 2 shared cores, medians; docs/symbolic.md):
building takes 30 ms; ``f`` has 1113 SX operations, ``jacobians`` 9258; the RK4 step is an MX
function with four calls of ``f``. Called from Python, interpreted: ``f`` 38 us, ``jacobians``
67 us, RK4 step 35 us, RK4 Jacobians 255 us (compiled with :meth:`SymbolicModel.compiled_rk4`:
step 27 us, Jacobians 80 us, compile 1.5 s at -O1); most of a single call is CasADi's Python
overhead (~25 us), inside a mapped call the compiled step is 2.2 us and its Jacobians 32 us.

The RK4 step is :func:`.discretize.rk4_step` applied to CasADi symbols: the classical RK4 (the
paper's Eq. (nonlinearequationdis) omits h inside the stages), the same arithmetic as the numpy step.
"""
from __future__ import annotations

import copy
from dataclasses import dataclass

import casadi as ca
import numpy as np
import pinocchio as pin

from ..errors import InputError, ModelError
from .discretize import rk4_step
from .layout import StateLayout
from . import so3
from .rotations import rate_matrix, rotation

_REVOLUTE = frozenset({"JointModelRX", "JointModelRY", "JointModelRZ", "JointModelRevoluteUnaligned"})
_PRISMATIC = frozenset({"JointModelPX", "JointModelPY", "JointModelPZ", "JointModelPrismaticUnaligned"})


# ---------------------------------------------------------------------- the tree, read from pinocchio
@dataclass(frozen=True)
class ArmJoint:
    """One 1-DOF joint of the arm, in pinocchio's terms (all numeric)."""

    name: str
    parent: int                 # body index of the parent (0: the free-flying base)
    rotation: np.ndarray        # joint placement in the parent joint frame (pinocchio jointPlacements)
    translation: np.ndarray
    axis: np.ndarray            # unit axis in the joint frame
    revolute: bool              # False: prismatic


@dataclass(frozen=True)
class KinematicTree:
    """Bodies 0 (the free-flying base) .. n (one per arm joint, parents before children).

    ``inertias[i]`` is body i's 6x6 spatial inertia in its joint frame *without* payload; the payload
    adds ``payload_mass * payload_unit_inertia`` to body ``payload_body``.
    """

    joints: tuple[ArmJoint, ...]
    inertias: tuple[np.ndarray, ...]
    gravity: np.ndarray             # world-frame gravity motion [linear, angular]
    payload_body: int
    payload_unit_inertia: np.ndarray

    @property
    def n_joints(self) -> int:
        return len(self.joints)

    @classmethod
    def from_pinocchio(cls, model: pin.Model, *, payload_joint: int, payload_offset: np.ndarray,
                       payload: float, name: str = "robot") -> "KinematicTree":
        """Read the tree of ``model`` (free-flyer root joint 1, then 1-DOF joints in velocity order).

        ``payload_joint`` (pinocchio joint index) currently carries ``payload`` kg at ``payload_offset``
        in its frame; that mass is taken out of the stored inertia so it can become a parameter.
        """
        if model.njoints < 2 or model.joints[1].shortname() != "JointModelFreeFlyer":
            raise ModelError(f"{name}: the symbolic model needs a free-flyer root joint")
        if not np.allclose(model.jointPlacements[1].homogeneous, np.eye(4)):
            raise ModelError(f"{name}: the free-flyer joint must sit at the world origin")
        if np.any(model.gravity.angular):
            raise ModelError(f"{name}: an angular gravity component is not supported")
        joints = [_arm_joint(model, j, name) for j in range(2, model.njoints)]
        unit = pin.Inertia(1.0, np.asarray(payload_offset, float), np.zeros((3, 3))).matrix()
        inertias = [model.inertias[j].matrix() for j in range(1, model.njoints)]
        body = payload_joint - 1
        inertias[body] = inertias[body] - payload * unit
        return cls(joints=tuple(joints), inertias=tuple(inertias), gravity=model.gravity.vector.copy(),
                   payload_body=body, payload_unit_inertia=unit)


def _arm_joint(model: pin.Model, j: int, name: str) -> ArmJoint:
    joint = model.joints[j]
    kind = joint.shortname()
    if kind not in _REVOLUTE | _PRISMATIC:
        raise ModelError(f"{name}: joint {model.names[j]!r} is a {kind}; the symbolic model supports "
                         f"revolute and prismatic 1-DOF joints only")
    if joint.idx_v != 6 + (j - 2):
        raise ModelError(f"{name}: joint {model.names[j]!r} has velocity index {joint.idx_v}, "
                         f"expected {6 + j - 2} (joints must be numbered in velocity order)")
    # The motion subspace S = [linear; angular] of a 1-DOF joint is constant: its axis.
    data = joint.createData()
    joint.calc(data, np.zeros(joint.nq))
    s = np.asarray(data.S, float).reshape(6)
    revolute = kind in _REVOLUTE
    axis = s[3:] if revolute else s[:3]
    placement = model.jointPlacements[j]
    return ArmJoint(name=model.names[j], parent=model.parents[j] - 1, rotation=placement.rotation.copy(),
                    translation=placement.translation.copy(), axis=axis / np.linalg.norm(axis),
                    revolute=revolute)


# ---------------------------------------------------------------------- spatial algebra (SX)
# Motions m = [v; w] and forces f = [f; n] in a body's own frame, pinocchio's ordering.
def _act_inv(rot, trans, m):
    """A motion given in a parent frame, expressed in a child frame placed at (rot, trans)."""
    v, w = m[:3], m[3:]
    return ca.vertcat(rot.T @ (v - ca.cross(trans, w)), rot.T @ w)


def _act_force(rot, trans, f):
    """A force given in a child frame placed at (rot, trans), expressed in the parent frame."""
    lin = rot @ f[:3]
    return ca.vertcat(lin, rot @ f[3:] + ca.cross(trans, lin))


def _cross_motion(m1, m2):
    v1, w1, v2, w2 = m1[:3], m1[3:], m2[:3], m2[3:]
    return ca.vertcat(ca.cross(w1, v2) + ca.cross(v1, w2), ca.cross(w1, w2))


def _cross_force(m, f):
    v, w, lin, ang = m[:3], m[3:], f[:3], f[3:]
    return ca.vertcat(ca.cross(w, lin), ca.cross(w, ang) + ca.cross(v, lin))


def _axis_rotation(axis: np.ndarray, angle):
    """Rodrigues' formula for a rotation of ``angle`` about the unit ``axis``."""
    k = ca.skew(ca.DM(axis))
    return ca.DM.eye(3) + ca.sin(angle) * k + (1 - ca.cos(angle)) * (k @ k)


def _joint_placement(joint: ArmJoint, q):
    """The child joint frame in the parent's at joint position q: placement * joint motion."""
    rot0, trans0 = ca.DM(joint.rotation), ca.DM(joint.translation)
    if joint.revolute:
        return rot0 @ _axis_rotation(joint.axis, q), trans0
    return rot0, trans0 + rot0 @ ca.DM(joint.axis) * q


def _subspace(joint: ArmJoint) -> ca.DM:
    s = np.zeros(6)
    start = 3 if joint.revolute else 0
    s[start:start + 3] = joint.axis
    return ca.sparsify(ca.DM(s))


def rnea(tree: KinematicTree, inertias, base_rotation, qj, v, a):
    """Generalised forces tau = M a + b for base attitude ``base_rotation`` (body to world; it only
    enters through gravity), joint positions ``qj``, pinocchio velocity ``v`` and acceleration ``a``."""
    n = tree.n_joints
    vel = [v[:6]]
    acc = [a[:6]]
    if np.any(tree.gravity):
        # Gravity as a fictitious upward acceleration of the world (pinocchio: a_0 = -g). The base
        # position is not needed: angular gravity is zero (checked when the tree is read).
        acc[0] = acc[0] + _act_inv(base_rotation, ca.DM.zeros(3), ca.DM(-tree.gravity))
    placements, subspaces = [], []
    for i, joint in enumerate(tree.joints):
        rot, trans = _joint_placement(joint, qj[i])
        s = _subspace(joint)
        vj = s * v[6 + i]
        vel.append(_act_inv(rot, trans, vel[joint.parent]) + vj)
        acc.append(_act_inv(rot, trans, acc[joint.parent]) + s * a[6 + i] + _cross_motion(vel[-1], vj))
        placements.append((rot, trans))
        subspaces.append(s)
    forces = []
    for i in range(n + 1):
        inertia = inertias[i]
        forces.append(inertia @ acc[i] + _cross_force(vel[i], inertia @ vel[i]))
    tau = [None] * n
    for i in reversed(range(n)):
        body = i + 1
        tau[i] = ca.dot(subspaces[i], forces[body])
        parent = tree.joints[i].parent
        forces[parent] = forces[parent] + _act_force(*placements[i], forces[body])
    return ca.vertcat(forces[0], *tau)


def ldl_solve(m, b):
    """Solve m x = b for a symmetric positive definite (symbolic) m by a dense LDL' factorisation."""
    n = m.shape[0]
    low = [[None] * n for _ in range(n)]
    d = [None] * n
    for j in range(n):
        d[j] = m[j, j] - sum(low[j][k] ** 2 * d[k] for k in range(j))
        for i in range(j + 1, n):
            low[i][j] = (m[i, j] - sum(low[i][k] * low[j][k] * d[k] for k in range(j))) / d[j]
    y = [None] * n
    for i in range(n):
        y[i] = b[i] - sum(low[i][k] * y[k] for k in range(i))
    x = [None] * n
    for i in reversed(range(n)):
        x[i] = y[i] / d[i] - sum(low[k][i] * x[k] for k in range(i + 1, n))
    return ca.vertcat(*x)


# ---------------------------------------------------------------------- the model
def _dynamics(tree: KinematicTree, layout: StateLayout, x, u, payload, chart_centre=None):
    """x_dot(x, u, payload) as an SX expression (the body of :attr:`SymbolicModel.f_payload`);
    ``chart_centre``: a 3x3 array, or an SX symbol (the chart a parameter: :attr:`SymbolicModel.f_theta`)."""
    att, att_rate = x[layout.attitude], x[layout.attitude_rate]
    if layout.attitude_form == "so3":
        centre = chart_centre if isinstance(chart_centre, ca.SX) else ca.DM(chart_centre)
        rot, rate = centre @ so3.exp3(att), ca.DM.eye(3)
    else:
        rot, rate = rotation(att), rate_matrix(att)
    v = ca.vertcat(rot.T @ x[layout.linear_velocity], rate @ att_rate, x[layout.joint_rates])
    inertias = [ca.sparsify(ca.DM(i)) for i in tree.inertias]
    inertias[tree.payload_body] = inertias[tree.payload_body] + payload * ca.sparsify(
        ca.DM(tree.payload_unit_inertia))
    qj = x[layout.joints]
    accel = ca.SX.sym("a", layout.n_coords)
    mass = ca.jacobian(rnea(tree, inertias, rot, qj, v, accel), accel)   # exact: RNEA is linear in a
    bias = rnea(tree, inertias, rot, qj, v, ca.SX.zeros(layout.n_coords))
    a = ldl_solve(mass, u - bias)
    vlin, omega = v[:3], v[3:6]
    p_ddot = rot @ (a[:3] + ca.cross(omega, vlin))
    if layout.attitude_form == "so3":
        return ca.vertcat(x[layout.linear_velocity], so3.chart_rate(att, omega), x[layout.joint_rates],
                          p_ddot, a[3:6], a[6:]), mass
    rate_dot = ca.reshape(ca.jtimes(ca.vec(rate), att, att_rate), 3, 3)   # E_dot by AD, not by hand
    return ca.vertcat(x[layout.rates], p_ddot, ca.solve(rate, a[3:6] - rate_dot @ att_rate), a[6:]), mass


class SymbolicModel:
    """CasADi functions of the free-flyer + arm dynamics on our state (see :class:`StateLayout`).

    Build with :meth:`from_robot`. Functions (``casadi.Function``, SX): ``f`` (x, u) -> x_dot,
    ``jacobians`` (x, u) -> (A, B), ``mass_matrix`` x -> M (pinocchio's velocity coordinates), all at
    the fixed :attr:`payload`; ``f_payload`` (x, u, payload) -> x_dot and ``mass_matrix_payload``
    (x, payload) -> M with the payload as a parameter; ``f_theta`` (x, u, theta) -> x_dot with every
    model parameter in theta (:meth:`model_parameters`: the payload, and the so3 chart centre). :meth:`rk4` and :meth:`rk4_jacobians` give the
    discrete step and its Jacobians, :meth:`compiled_rk4` both compiled to C.
    """

    def __init__(self, tree: KinematicTree, *, payload: float = 0.0, name: str = "robot",
                 attitude_form: str = "euler", chart_centre=None):
        self.tree = tree
        self.name = name
        self.layout = StateLayout(tree.n_joints, attitude_form)
        self.chart_centre = np.eye(3) if chart_centre is None else np.asarray(chart_centre, dtype=float)
        x, u, m = ca.SX.sym("x", self.nx), ca.SX.sym("u", self.nu), ca.SX.sym("payload")
        xdot, mass = _dynamics(tree, self.layout, x, u, m, self.chart_centre)
        self.f_payload = ca.Function("f_payload", [x, u, m], [xdot], ["x", "u", "payload"], ["xdot"])
        self.f_theta = self.f_payload     # (x, u, theta) -> x_dot, theta = model_parameters(payload)
        if attitude_form == "so3":        # the chart centre a parameter too: one compiled model for every chart
            C = ca.SX.sym("C", 3, 3)
            theta = ca.vertcat(m, ca.vec(C))
            self.f_theta = ca.Function("f_theta", [x, u, theta], [_dynamics(tree, self.layout, x, u, m, C)[0]],
                                       ["x", "u", "theta"], ["xdot"])
        self.mass_matrix_payload = ca.Function("mass_matrix_payload", [x, m], [mass], ["x", "payload"], ["M"])
        self._fix_payload(payload)

    @classmethod
    def from_robot(cls, robot) -> "SymbolicModel":
        """The symbolic twin of a :class:`~ompl_lqr.model.robot.RobotModel`, at its current payload."""
        frame = robot.pin_model.frames[robot.ee_frame_id]
        tree = KinematicTree.from_pinocchio(robot.pin_model, payload_joint=frame.parentJoint,
                                            payload_offset=frame.placement.translation,
                                            payload=robot.payload, name=robot.name)
        return cls(tree, payload=robot.payload, name=robot.name, attitude_form=robot.attitude_form,
                   chart_centre=robot.chart_centre)

    def model_parameters(self, payload: float | None = None, chart_centre=None) -> np.ndarray:
        """The value of :attr:`f_theta`'s theta: [payload] (Euler), [payload, vec(C)] (so3, C column
        by column); defaults: this model's payload and chart centre."""
        payload = self.payload if payload is None else float(payload)
        if self.layout.attitude_form != "so3":
            return theta_value(payload)
        return theta_value(payload, self.chart_centre if chart_centre is None else chart_centre)

    def with_payload(self, mass: float) -> "SymbolicModel":
        """The same robot holding ``mass`` kg at the end-effector (as ``RobotModel.set_payload``);
        shares the parametric dynamics, so nothing is rebuilt."""
        other = copy.copy(self)
        other._fix_payload(mass)
        return other

    def _fix_payload(self, mass: float) -> None:
        """(Re)define the functions that have the payload fixed at ``mass``."""
        self.payload = _check_payload(mass)
        x, u = self._symbols(ca.SX)
        self.f = ca.Function("f", [x, u], [self.f_payload(x, u, self.payload)], ["x", "u"], ["xdot"])
        self.jacobians = _jacobian_function(self.f, "f_jac", self.nx, self.nu)
        self.mass_matrix = ca.Function("mass_matrix", [x], [self.mass_matrix_payload(x, self.payload)],
                                       ["x"], ["M"])

    # ------------------------------------------------------------------ sizes
    @property
    def nx(self) -> int:
        return self.layout.nx

    @property
    def nu(self) -> int:
        return self.layout.nu

    # ------------------------------------------------------------------ discrete time
    def rk4(self, h: float) -> ca.Function:
        """One classical RK4 step x_{k+1} = F(x_k, u_k) of length ``h`` [s] with u held constant.

        An MX function with four calls of :attr:`f`, so it stays small (and so does its C code).
        """
        h = _check_step(h)
        x, u = self._symbols(ca.MX)
        return ca.Function("F", [x, u], [rk4_step(self.f, x, u, h)], ["x", "u"], ["xnext"])

    def rk4_jacobians(self, h: float) -> ca.Function:
        """(x, u) -> (A_d, B_d) = dF/dx, dF/du of :meth:`rk4`, exact.

        For an explicit Runge-Kutta method the derivative of the step is the same step applied to the
        variational equation D' = A(x, u) D + [0 B(x, u)], D = d(x, u)-sensitivity of x, so this is
        RK4 on (x, D) with the SX Jacobians :attr:`jacobians`: 2.5x faster interpreted than CasADi's
        AD through the MX step, and its C code calls the small ``f``/``f_jac`` only.
        """
        h = _check_step(h)
        nx, nu = self.nx, self.nu
        x, u = self._symbols(ca.MX)
        seed_u = ca.horzcat(ca.MX.zeros(nu, nx), ca.MX.eye(nu))

        def variational(z, w):
            xs, sens = z[:, 0], z[:, 1:]
            a, b = self.jacobians(xs, w)
            return ca.horzcat(self.f(xs, w), a @ sens + b @ seed_u)

        start = ca.horzcat(x, ca.MX.eye(nx), ca.MX.zeros(nx, nu))
        end = rk4_step(variational, start, u, h)
        return ca.Function("F_jac", [x, u], [end[:, 1:nx + 1], end[:, nx + 1:]], ["x", "u"], ["A", "B"])

    def compiled_rk4(self, h: float, **options) -> tuple[ca.Function, ca.Function]:
        """:meth:`rk4` and :meth:`rk4_jacobians` compiled to C (options go to
        :func:`.codegen.compile_functions`); the interpreted ones when there is no compiler.

        The library also holds ``jac_F`` (the same Jacobians in the form ``casadi.external`` looks
        for), so the compiled step can be differentiated inside an NLP without interpreted code.
        """
        from . import codegen

        step, jac = self.rk4(h), self.rk4_jacobians(h)
        x, u = self._symbols(ca.MX)
        out = ca.MX.sym("out_xnext", self.nx)
        jac_step = ca.Function("jac_F", [x, u, out], jac(x, u), ["x", "u", "out_xnext"],
                               ["jac_xnext_x", "jac_xnext_u"])
        step_c, jac_c, _ = codegen.compile_functions([step, jac, jac_step],
                                                     name=f"{_c_name(self.name)}_rk4", **options)
        return step_c, jac_c

    # ------------------------------------------------------------------ construction details
    def _symbols(self, kind):
        return kind.sym("x", self.nx), kind.sym("u", self.nu)


def _jacobian_function(fun: ca.Function, name: str, nx: int, nu: int) -> ca.Function:
    """(x, u) -> (dy/dx, dy/du) of an SX function y = fun(x, u)."""
    x, u = ca.SX.sym("x", nx), ca.SX.sym("u", nu)
    y = fun(x, u)
    return ca.Function(name, [x, u], [ca.jacobian(y, x), ca.jacobian(y, u)], ["x", "u"], ["A", "B"])


def _check_payload(mass) -> float:
    mass = float(mass)
    if not np.isfinite(mass) or mass < 0:
        raise InputError("payload", mass, "must be a finite mass >= 0 kg")
    return mass


def _check_step(h) -> float:
    h = float(h)
    if not np.isfinite(h) or h <= 0:
        raise InputError("h", h, "the RK4 step must be a finite time > 0 s")
    return h


def _c_name(name: str) -> str:
    """A C identifier made of the robot name (generated function names must be valid C)."""
    cleaned = "".join(c if c.isalnum() else "_" for c in name)
    return cleaned if cleaned[:1].isalpha() else f"m_{cleaned}"


def theta_value(payload: float, chart_centre=None) -> np.ndarray:
    """theta of :attr:`SymbolicModel.f_theta`: [payload], or [payload, vec(C)] (C column by column)
    with an so3 chart centre C."""
    chart = () if chart_centre is None else np.asarray(chart_centre, dtype=float).ravel(order="F")
    return np.concatenate([[float(payload)], chart])
