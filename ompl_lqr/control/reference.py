"""References for tracking: sampling a Trajectory on the controller's grid, adapting base-only plans
to the full robot state, and smooth rest-to-rest references with consistent inputs (for tests/demos).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..validation import as_array
from ..errors import InputError
from ..model.state_map import StateMap
from ..trajectory import Trajectory

UNTIMED_KINDS = ("planned", "smoothed")


@dataclass(frozen=True)
class GridReference:
    """A reference sampled every ``dt`` from ``t0``: xs (K+1, nx), us (K+1, nu); the last ``tail``
    samples hold the final state (the horizon's look-ahead past the reference's end)."""

    t0: float
    dt: float
    xs: np.ndarray
    us: np.ndarray
    tail: int

    @property
    def size(self) -> int:
        return self.xs.shape[0]

    def index(self, t: float) -> int:
        """The grid stage of time ``t`` (nearest), clamped so a window of ``tail`` stages fits."""
        k = int(round((t - self.t0) / self.dt))
        return int(np.clip(k, 0, self.size - 1 - self.tail))

    def linearize(self, model) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(A_k, B_k, g_k), k = 0..size-2, of a DiscreteModel along the grid (affine g: the step's
        mismatch F(x_k, u_k) - x_{k+1})."""
        return model.linearize_along(self.xs, self.us[:-1])

    def window(self, k: int, n: int) -> tuple[np.ndarray, np.ndarray]:
        """States k..k+n and inputs k..k+n-1 (clamped to the end)."""
        idx = np.minimum(np.arange(k, k + n + 1), self.size - 1)
        return self.xs[idx], self.us[idx[:-1]]


def sample_on_grid(reference: Trajectory, dt: float, tail: int = 0, hold_inputs=None) -> GridReference:
    """Sample ``reference`` every ``dt`` over its duration (states linearly, inputs zero-order hold),
    then ``tail`` more stages at the final state with inputs ``hold_inputs`` (default zeros: at rest
    in free flight no input is needed)."""
    check_timed(reference)
    n = int(np.floor(reference.duration / dt + 1e-9)) + 1
    times = reference.t[0] + dt * np.arange(n)
    xs = np.column_stack([np.interp(times, reference.t, reference.x[:, i]) for i in range(reference.x.shape[1])])
    k = np.clip(np.searchsorted(reference.t, times + 1e-12, side="right") - 1, 0, len(reference) - 1)
    us = reference.u[k]
    if tail:
        hold = np.zeros(reference.u.shape[1]) if hold_inputs is None else as_array(hold_inputs, "hold_inputs",
                                                                                   (reference.u.shape[1],))
        xs = np.vstack([xs, np.repeat(xs[-1:], tail, axis=0)])
        us = np.vstack([us, np.repeat(hold[None], tail, axis=0)])
    return GridReference(float(reference.t[0]), float(dt), xs, us, int(tail))


def check_timed(reference: Trajectory) -> None:
    if not isinstance(reference, Trajectory):
        raise InputError("reference", type(reference).__name__, "expected a Trajectory")
    if len(reference) < 2:
        raise InputError("reference", len(reference), "a reference needs at least two samples")
    if reference.kind in UNTIMED_KINDS:
        raise InputError("reference.kind", reference.kind,
                         "an untimed path cannot be tracked: re-time it first (kind 'retimed')")


def full_state_reference(reference: Trajectory, robot, joint_targets=None) -> Trajectory:
    """A reference with the robot's full state and inputs.

    Planners plan the 12 base states (paper, 'Nonlinear MPC using PANOC': the arm is commanded
    directly to a desired state): a base-only reference (12 states, 6 inputs) gets the arm
    joints at ``joint_targets`` (default 0) at rest and zero joint torques. A full reference is
    returned unchanged (``joint_targets`` then overrides the arm's joint references if given).
    """
    lay = robot.layout
    base = StateMap.robot_base(lay)
    full_x = _full_columns(reference.x, robot.nx, base.embed, base.states.size, "reference.x", "state")
    if joint_targets is not None:
        q = as_array(joint_targets, "joint_targets", (lay.n_joints,))
        full_x[:, lay.joints] = q
        full_x[:, lay.joint_rates] = 0.0
    full_u = _full_columns(reference.u, robot.nu, base.embed_inputs, base.inputs.size, "reference.u", "input")
    meta = {**reference.meta, "state_names": lay.state_names(), "input_names": lay.input_names()}
    return Trajectory(reference.t.copy(), full_x, full_u, meta)


def _full_columns(rows: np.ndarray, n_full: int, embed, n_base: int, field: str, what: str) -> np.ndarray:
    """``rows`` with the full width: a copy if it has it, embedded if it has the base's."""
    if rows.shape[1] == n_full:
        return rows.copy()
    if rows.shape[1] == n_base:
        return embed(rows)
    raise InputError(field, rows.shape, f"need {n_full} (full) or {n_base} (base) {what} columns")


def inputs_for_motion(system, xs: np.ndarray, xdots: np.ndarray, tol: float = 1e-6) -> np.ndarray:
    """Inputs that make ``system`` follow the state derivatives ``xdots`` at states ``xs``.

    For control-affine, fully actuated systems (the free-flyer and its arm, the example systems):
    f(x, u) = f(x, 0) + B(x) u, so u = B^+ (x_dot - f(x, 0)). Raises if the motion is not reachable.
    """
    us = np.empty((xs.shape[0], system.nu))
    zero = np.zeros(system.nu)
    for k, (x, xd) in enumerate(zip(xs, xdots)):
        _, B = system.jacobians(x, zero)
        drift = system.f(x, zero)
        us[k] = np.linalg.lstsq(B, xd - drift, rcond=None)[0]
        residual = np.abs(system.f(x, us[k]) - xd).max()
        if residual > tol * max(1.0, np.abs(xd).max()):
            raise InputError("motion", k, f"not reachable by any input (residual {residual:.3g}); "
                                          "is the system under-actuated?")
    return us


def rest_to_rest_reference(system, start, goal, duration: float, dt: float = 0.05) -> Trajectory:
    """A smooth quintic move of every coordinate from ``start`` to ``goal`` (states of a
    second-order system x = [coords, rates], at rest at both ends) with the inputs that realise it.
    A so3 robot's attitude follows the slerp (geodesic) between the two rotations with the same
    quintic progress (a half turn: the way ``goal``'s rotation vector points)."""
    nq = system.nx // 2
    x0 = as_array(start, "start", (system.nx,))
    x1 = as_array(goal, "goal", (system.nx,))
    if not (np.isfinite(duration) and duration > 0):
        raise InputError("duration", duration, "must be a positive number of seconds")
    t = np.arange(0.0, duration + 0.5 * dt, dt)
    s = np.clip(t / duration, 0.0, 1.0)
    blend = 10 * s**3 - 15 * s**4 + 6 * s**5
    dblend = (30 * s**2 - 60 * s**3 + 30 * s**4) / duration
    ddblend = (60 * s - 180 * s**2 + 120 * s**3) / duration**2
    delta = x1[:nq] - x0[:nq]
    q = x0[:nq] + blend[:, None] * delta
    qd = dblend[:, None] * delta
    qdd = ddblend[:, None] * delta
    xs, xdots = np.hstack([q, qd]), np.hstack([qd, qdd])
    if getattr(getattr(system, "layout", None), "attitude_form", "euler") == "so3":
        _slerp_attitude(system, x0, x1, (blend, dblend, ddblend), xs, xdots)
    us = inputs_for_motion(system, xs, xdots)
    meta = {"kind": "retimed", "source": "rest_to_rest_reference"}
    if hasattr(system, "layout"):
        meta.update(state_names=system.layout.state_names(), input_names=system.layout.input_names())
    return Trajectory(t, xs, us, meta)


def _slerp_attitude(robot, x0, x1, progress, xs, xdots) -> None:
    """Overwrite the attitude rows of ``xs``/``xdots`` (so3 robot) by the slerp R0 -> R1 at
    progress (s, s_dot, s_ddot): phi on the branch continuing from x0's, omega = s_dot w."""
    from ..model import so3

    lay = robot.layout
    hint = so3.exp3(x0[lay.attitude]).T @ (x1[lay.attitude] - x0[lay.attitude])   # in R0's body frame
    Rs, omega, omega_dot = so3.geodesic(robot.rotation(x0), robot.rotation(x1), *progress, hint=hint)
    phi = x0[lay.attitude]
    for k, R in enumerate(Rs):
        phi = robot.attitude_coordinates(R, near=phi)
        xs[k, lay.attitude], xs[k, lay.attitude_rate] = phi, omega[k]
        xdots[k, lay.attitude], xdots[k, lay.attitude_rate] = so3.chart_rate(phi, omega[k]), omega_dot[k]
