"""A free-flying robot with an arm, loaded from a URDF with pinocchio (free-flyer root joint).

Gives the paper's continuous dynamics x_dot = f(x, u) from G(x) q_ddot + D(x, q_dot) q_dot = tau
(pinocchio's CRBA, Coriolis matrix and ABA), its analytical Jacobians (pinocchio's ABA derivatives
chained through the Euler-angle maps), and the conversion between our state and pinocchio's (q, v).
The state layout is in :mod:`ompl_lqr.model.layout`. ``attitude="so3"`` swaps the ZYX Euler angles
and their rates for a rotation vector about a chart centre and the body angular velocity (no
singularity: :mod:`.so3_dynamics`); the Euler form stays the default (the paper's).
"""
from __future__ import annotations

import logging
from math import cos, sin
from pathlib import Path

import numpy as np
import pinocchio as pin

from .. import resources
from ..validation import as_array
from ..errors import InputError, ModelError
from . import rotations as rot
from . import so3, so3_dynamics
from .aba_chain import chained_aba_derivatives
from .description import RobotDescription, check_collision_radius
from .inertia_checks import check_bodies, check_urdf_links
from .layout import StateLayout
from .limits import ActuatorLimits

log = logging.getLogger(__name__)
__all__ = ["RobotDescription", "RobotModel"]


class RobotModel:
    """Free-flyer + arm dynamics on our minimal state (see :class:`StateLayout`).

    Build with :meth:`load` (a shipped robot by name, or a YAML description) or :meth:`from_urdf`.
    """

    def __init__(self, model: pin.Model, *, name: str, end_effector: str = "end_effector",
                 limits: ActuatorLimits | None = None, collision_radius: float = 0.25,
                 urdf: Path | None = None, attitude: str = "euler"):
        _check_structure(model, name)
        check_bodies(model, urdf.name if urdf is not None else name)
        if not model.existFrame(end_effector):
            raise ModelError(f"{name}: end-effector frame {end_effector!r} is not in the URDF")
        model.gravity = pin.Motion.Zero()  # free flight in orbit: no gravity in the body frame
        self.pin_model = model
        self.data = model.createData()
        self.name = name
        self.urdf = urdf
        self.layout = StateLayout(model.nv - 6, attitude)
        self.chart_centre = np.eye(3)      # so3 form: R = chart_centre exp(phi)
        self.end_effector = end_effector
        self.ee_frame_id = model.getFrameId(end_effector)
        self.collision_radius = check_collision_radius(collision_radius, name)
        self.limits = limits if limits is not None else ActuatorLimits.unlimited(self.nu)
        if self.limits.size != self.nu:
            raise ModelError(f"{name}: limits have {self.limits.size} entries, the model has {self.nu} inputs")
        frame = model.frames[self.ee_frame_id]
        self._ee_joint = frame.parentJoint
        self._ee_offset = frame.placement.translation.copy()
        self._ee_joint_inertia = model.inertias[self._ee_joint].copy()
        self.payload = 0.0

    # ------------------------------------------------------------------ construction
    @classmethod
    def from_urdf(cls, path: str | Path, *, name: str | None = None, end_effector: str = "end_effector",
                  limits: ActuatorLimits | None = None, collision_radius: float = 0.25,
                  attitude: str = "euler") -> "RobotModel":
        """Load any URDF whose root link floats freely in space (a free-flyer joint is added)."""
        path = Path(path)
        if not path.is_file():
            raise ModelError(f"URDF file not found: {path}")
        check_urdf_links(path)
        try:
            model = pin.buildModelFromUrdf(str(path), pin.JointModelFreeFlyer())
        except (RuntimeError, ValueError) as exc:
            raise ModelError(f"{path}: malformed URDF ({str(exc).strip().splitlines()[0]})") from None
        return cls(model, name=name or path.stem, end_effector=end_effector, limits=limits,
                   collision_radius=collision_radius, urdf=path, attitude=attitude)

    @classmethod
    def load(cls, robot: str | Path = "astrobee_arm", attitude: str = "euler") -> "RobotModel":
        """A shipped robot by name (``astrobee_arm``: the paper's; ``astrobee_real``) or a YAML file;
        ``attitude``: ``"euler"`` (the paper's ZYX angles and rates) or ``"so3"`` (no singularity)."""
        path = Path(robot)
        if path.suffix not in (".yaml", ".yml"):
            if path.suffix == ".urdf":
                log.warning("%s: a URDF without a robot description has unlimited actuators "
                            "(data/robots/*.yaml gives limits)", path.name)
                return cls.from_urdf(path, attitude=attitude)
            path = resources.robot_file(str(robot))
            if not path.is_file():
                raise ModelError(f"unknown robot {robot!r}: no {path.name} in {path.parent}")
        desc = RobotDescription.from_yaml(path)
        robot_model = cls.from_urdf(desc.urdf, name=desc.name, end_effector=desc.end_effector,
                                    collision_radius=desc.collision_radius, attitude=attitude)
        robot_model.limits = desc.actuator_limits(robot_model.layout)
        return robot_model

    # ------------------------------------------------------------------ sizes and names
    @property
    def attitude_form(self) -> str:
        """``"euler"`` or ``"so3"`` (:class:`StateLayout`)."""
        return self.layout.attitude_form

    @property
    def nx(self) -> int:
        return self.layout.nx

    @property
    def nu(self) -> int:
        return self.layout.nu

    @property
    def n_joints(self) -> int:
        return self.layout.n_joints

    def summary(self) -> str:
        m = self.pin_model
        masses = ", ".join(f"{m.names[j]} {m.inertias[j].mass:.4g} kg" for j in range(1, m.njoints))
        return (f"robot {self.name}: {self.nx} states, {self.nu} inputs, {self.n_joints} arm joints, "
                f"total mass {self.total_mass():.4g} kg (bodies per joint: {masses}); "
                f"end-effector {self.end_effector}, payload {self.payload:g} kg")

    def total_mass(self) -> float:
        return float(sum(self.pin_model.inertias[j].mass for j in range(1, self.pin_model.njoints)))

    # ------------------------------------------------------------------ payload
    def set_payload(self, mass: float) -> None:
        """Hold a point mass ``mass`` [kg] at the end-effector (0 releases it); no reload needed."""
        mass = float(mass)
        if not np.isfinite(mass) or mass < 0:
            raise InputError("payload", mass, "must be a finite mass >= 0 kg")
        extra = pin.Inertia(mass, self._ee_offset, np.zeros((3, 3)))
        self.pin_model.inertias[self._ee_joint] = self._ee_joint_inertia + extra
        self.payload = mass

    # ------------------------------------------------------------------ state conversion
    def check_state(self, x, field: str = "x") -> np.ndarray:
        return as_array(x, field, (self.nx,))

    def check_input(self, u, field: str = "u") -> np.ndarray:
        return as_array(u, field, (self.nu,))

    def to_pinocchio(self, x) -> tuple[np.ndarray, np.ndarray]:
        """Our state -> pinocchio configuration q (position, quaternion xyzw, joints) and velocity v
        (body-frame linear and angular velocity, joint rates)."""
        x = self.check_state(x)
        if self.attitude_form == "so3":
            return so3_dynamics.to_pinocchio(self, x)
        lay = self.layout
        eul = x[lay.attitude]
        R = rot.rotation(eul)
        quat = pin.Quaternion(R).coeffs()
        q = np.concatenate([x[lay.position], quat, x[lay.joints]])
        v = np.concatenate([R.T @ x[lay.linear_velocity], rot.rate_matrix(eul) @ x[lay.attitude_rate],
                            x[lay.joint_rates]])
        return q, v

    def from_pinocchio(self, q, v) -> np.ndarray:
        """Pinocchio (q, v) -> our state."""
        q = as_array(q, "q", (self.pin_model.nq,))
        v = as_array(v, "v", (self.pin_model.nv,))
        if self.attitude_form == "so3":
            return so3_dynamics.from_pinocchio(self, q, v)
        R = pin.Quaternion(q[3:7] / np.linalg.norm(q[3:7])).toRotationMatrix()
        eul = rot.euler_from_rotation(R)
        return np.concatenate([q[:3], eul, q[7:], R @ v[:3], np.linalg.solve(rot.rate_matrix(eul), v[3:6]), v[6:]])

    # ------------------------------------------------------------------ the paper's G and D
    def mass_matrix(self, x) -> np.ndarray:
        """G: the generalised inertia matrix (pinocchio's CRBA) in pinocchio's velocity coordinates."""
        q, _ = self.to_pinocchio(x)
        M = pin.crba(self.pin_model, self.data, q)
        return np.triu(M) + np.triu(M, 1).T  # older pinocchio fills only the upper triangle

    def coriolis_matrix(self, x) -> np.ndarray:
        """D: the convective inertia matrix (pinocchio's Coriolis matrix), D v = Coriolis/centrifugal."""
        q, v = self.to_pinocchio(x)
        return pin.computeCoriolisMatrix(self.pin_model, self.data, q, v).copy()

    # ------------------------------------------------------------------ dynamics
    def f(self, x, u) -> np.ndarray:
        """x_dot = f(x, u): the free-flyer + arm dynamics (no gravity in orbit)."""
        x = self.check_state(x)
        u = self.check_input(u)
        return self._f(x, u)

    # ------------------------------------------------------------------ attitude
    def rotation(self, x) -> np.ndarray:
        """Body-to-world rotation matrix of state ``x``."""
        att = self.check_state(x)[self.layout.attitude]
        return so3_dynamics.rotation(self, att) if self.attitude_form == "so3" else rot.rotation(att)

    def attitude_coordinates(self, R, near=None) -> np.ndarray:
        """The state's attitude entries for rotation ``R``: ZYX Euler angles, or the rotation vector
        about the chart centre (the branch nearest ``near`` if given)."""
        R = as_array(R, "rotation", (3, 3))
        if self.attitude_form == "euler":
            return rot.euler_from_rotation(R)
        phi = so3.log3(self.chart_centre.T @ R)
        return phi if near is None else so3.nearest_rotation_vector(phi, as_array(near, "near", (3,)))

    def set_chart_centre(self, R) -> None:
        """so3 form: re-centre the chart (R = centre exp(phi)); states made before keep their meaning
        only through :meth:`rotation` (convert them with :meth:`attitude_coordinates`)."""
        if self.attitude_form != "so3":
            raise InputError("attitude", self.attitude_form, "only the so3 form has a chart centre")
        R = as_array(R, "chart_centre", (3, 3))
        if not np.allclose(R.T @ R, np.eye(3), atol=1e-9) or np.linalg.det(R) <= 0:
            raise InputError("chart_centre", R.tolist(), "must be a rotation matrix (orthonormal, det +1)")
        self.chart_centre = R.copy()

    def state_from_euler(self, x, field: str = "x") -> np.ndarray:
        """A state written in the Euler layout (ZYX angles, Euler rates: a scene's) in this robot's
        form (so3: the rotation vector about the chart centre and the body angular velocity)."""
        x = self.check_state(x, field).copy()
        if self.attitude_form == "euler":
            return x
        lay = self.layout
        eta = x[lay.attitude].copy()
        x[lay.attitude] = self.attitude_coordinates(rot.rotation(eta))
        x[lay.attitude_rate] = rot.rate_matrix(eta) @ x[lay.attitude_rate]
        return x

    def align_state(self, x: np.ndarray, x_ref: np.ndarray) -> np.ndarray:
        """``x`` with its rotation vector on the branch nearest ``x_ref``'s (so3; the same rotation),
        so an error x - x_ref never carries a 2 pi jump after a shadow switch; Euler: ``x``."""
        if self.attitude_form == "euler":
            return x
        x = x.copy()
        x[self.layout.attitude] = so3.nearest_rotation_vector(x[self.layout.attitude], x_ref[self.layout.attitude])
        return x

    def wrap_state(self, x: np.ndarray) -> np.ndarray:
        """The same physical state with the rotation vector kept short (so3: its shadow once
        |phi| > 1.5 pi, :func:`.so3.shadow`); the Euler state unchanged. The simulator calls this
        after every control step."""
        if self.attitude_form == "euler":
            return x
        x = x.copy()
        x[self.layout.attitude] = so3.shadow(x[self.layout.attitude])
        return x

    def _f(self, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        # Hot path (plant, re-timing): scalar closed forms instead of small numpy calls.
        if self.attitude_form == "so3":
            return so3_dynamics.f(self, x, u)
        lay = self.layout
        roll, pitch, yaw = x[3], x[4], x[5]
        cr, sr, cp, sp, cy, sy = cos(roll), sin(roll), cos(pitch), sin(pitch), cos(yaw), sin(yaw)
        R = np.array(rot.rotation_entries(cr, sr, cp, sp, cy, sy))
        dr, dp, dy = x[lay.attitude_rate]
        omega = np.array([dr - sp * dy, cr * dp + sr * cp * dy, -sr * dp + cr * cp * dy])
        vlin = R.T @ x[lay.linear_velocity]
        q = np.concatenate([x[lay.position], _quaternion_xyzw(cr, sr, cp, sp, cy, sy), x[lay.joints]])
        v = np.concatenate([vlin, omega, x[lay.joint_rates]])
        a = pin.aba(self.pin_model, self.data, q, v, u)
        # E_dot eta_dot with E_dot = dE/droll * roll_dot + dE/dpitch * pitch_dot
        edot_etadot = np.array([-cp * dp * dy,
                                -sr * dr * dp + (cr * cp * dr - sr * sp * dp) * dy,
                                -cr * dr * dp + (-sr * cp * dr - cr * sp * dp) * dy])
        alpha = a[3:6] - edot_etadot
        tp = sp / cp
        xdot = np.empty(self.nx)
        xdot[lay.coords] = x[lay.rates]
        xdot[lay.linear_velocity] = R @ (a[:3] + so3.cross(omega, vlin))
        xdot[lay.attitude_rate] = (alpha[0] + sr * tp * alpha[1] + cr * tp * alpha[2],
                                   cr * alpha[1] - sr * alpha[2],
                                   (sr * alpha[1] + cr * alpha[2]) / cp)
        xdot[lay.joint_rates] = a[6:]
        return xdot

    def jacobians(self, x, u) -> tuple[np.ndarray, np.ndarray]:
        """Continuous Jacobians A = df/dx, B = df/du from pinocchio's analytical ABA derivatives."""
        x = self.check_state(x)
        u = self.check_input(u)
        if self.attitude_form == "so3":
            return so3_dynamics.jacobians(self, x, u)
        lay, nx, nv = self.layout, self.nx, self.layout.n_coords
        ia, il, iw = lay.attitude, lay.linear_velocity, lay.attitude_rate
        eul, pdot, euldot = x[ia], x[il], x[iw]
        R, E = rot.rotation(eul), rot.rate_matrix(eul)
        dR = rot.rotation_derivatives(eul)
        e_roll, e_pitch = rot.rate_matrix_derivatives(eul)
        e_rr, e_rp, e_pp = rot.rate_matrix_second_derivatives(eul)
        q, v = self.to_pinocchio(x)
        vlin, omega = v[:3], v[3:6]

        # d(tangent of q)/dx and dv/dx (pinocchio perturbs q on the right: q (+) delta).
        dq_dx = np.zeros((nv, nx))
        dq_dx[0:3, lay.position] = R.T
        dq_dx[3:6, ia] = E
        dq_dx[6:, lay.joints] = np.eye(self.n_joints)
        dv_dx = np.zeros((nv, nx))
        dv_dx[0:3, ia] = np.stack([dR[i].T @ pdot for i in range(3)], axis=1)
        dv_dx[0:3, il] = R.T
        dv_dx[3:6, ia] = np.stack([e_roll @ euldot, e_pitch @ euldot, np.zeros(3)], axis=1)
        dv_dx[3:6, iw] = E
        dv_dx[6:, lay.joint_rates] = np.eye(self.n_joints)

        a, da_dx, da_du = chained_aba_derivatives(self, q, v, u, dq_dx, dv_dx)

        A = np.zeros((nx, nx))
        B = np.zeros((nx, self.nu))
        A[lay.coords, lay.rates] = np.eye(nv)

        # p_ddot = R (a_lin + omega x v_lin)
        acc = a[:3] + np.cross(omega, vlin)
        dacc_dx = da_dx[0:3] + rot.skew(omega) @ dv_dx[0:3] - rot.skew(vlin) @ dv_dx[3:6]
        A[il] = R @ dacc_dx
        A[il, ia] += np.stack([dR[i] @ acc for i in range(3)], axis=1)
        B[il] = R @ da_du[0:3]

        # eta_ddot = E^-1 (alpha - E_dot eta_dot), E_dot = E_roll roll_dot + E_pitch pitch_dot
        e_dot = e_roll * euldot[0] + e_pitch * euldot[1]
        rhs = a[3:6] - e_dot @ euldot
        e_inv = np.linalg.inv(E)
        drhs_dx = da_dx[3:6].copy()
        drhs_dx[:, ia.start + 0] -= (e_rr * euldot[0] + e_rp * euldot[1]) @ euldot
        drhs_dx[:, ia.start + 1] -= (e_rp * euldot[0] + e_pp * euldot[1]) @ euldot
        drhs_dx[:, iw] -= e_dot
        drhs_dx[:, iw.start + 0] -= e_roll @ euldot
        drhs_dx[:, iw.start + 1] -= e_pitch @ euldot
        A[iw] = e_inv @ drhs_dx
        eta_dd = e_inv @ rhs
        A[iw, ia.start + 0] -= e_inv @ (e_roll @ eta_dd)
        A[iw, ia.start + 1] -= e_inv @ (e_pitch @ eta_dd)
        B[iw] = e_inv @ da_du[3:6]

        A[lay.joint_rates] = da_dx[6:]
        B[lay.joint_rates] = da_du[6:]
        return A, B

    # ------------------------------------------------------------------ kinematics
    def end_effector_position(self, x) -> np.ndarray:
        """World position of the end-effector frame."""
        q, _ = self.to_pinocchio(x)
        pin.framesForwardKinematics(self.pin_model, self.data, q)
        return self.data.oMf[self.ee_frame_id].translation.copy()

    def body_placements(self, x) -> dict[str, np.ndarray]:
        """4x4 world placements of every URDF link frame (for collision checks and replay)."""
        q, _ = self.to_pinocchio(x)
        pin.framesForwardKinematics(self.pin_model, self.data, q)
        return {f.name: self.data.oMf[i].homogeneous.copy()
                for i, f in enumerate(self.pin_model.frames) if f.type == pin.FrameType.BODY}

    def hover_state(self, position=(0.0, 0.0, 0.0), attitude=(0.0, 0.0, 0.0), joints=None) -> np.ndarray:
        """A state at rest at the given pose (``attitude``: the state's attitude entries, ZYX angles or the
        so3 rotation vector about the chart centre; :meth:`attitude_coordinates` converts a rotation)."""
        x = np.zeros(self.nx)
        x[self.layout.position] = position
        x[self.layout.attitude] = attitude
        if joints is not None:
            x[self.layout.joints] = joints
        return x


def _check_structure(model: pin.Model, name: str) -> None:
    if model.njoints < 2 or model.joints[1].shortname() != "JointModelFreeFlyer":
        raise ModelError(f"{name}: the root joint must be a free-flyer")
    for j in range(2, model.njoints):
        if model.joints[j].nq != 1 or model.joints[j].nv != 1:
            raise ModelError(f"{name}: joint {model.names[j]!r} is not a 1-DOF joint "
                             f"({model.joints[j].shortname()}); only revolute/prismatic arms are supported")


def _quaternion_xyzw(cr, sr, cp, sp, cy, sy) -> np.ndarray:
    """Unit quaternion (x, y, z, w) of R = Rz(yaw) Ry(pitch) Rx(roll) from the half-angle products."""
    c1, s1 = np.sqrt((1 + cr) / 2), np.copysign(np.sqrt((1 - cr) / 2), sr)
    c2, s2 = np.sqrt((1 + cp) / 2), np.copysign(np.sqrt((1 - cp) / 2), sp)
    c3, s3 = np.sqrt((1 + cy) / 2), np.copysign(np.sqrt((1 - cy) / 2), sy)
    return np.array([s1 * c2 * c3 - c1 * s2 * s3, c1 * s2 * c3 + s1 * c2 * s3,
                     c1 * c2 * s3 - s1 * s2 * c3, c1 * c2 * c3 + s1 * s2 * s3])
