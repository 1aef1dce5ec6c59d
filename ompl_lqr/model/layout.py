"""The state and input layout of a free-flyer with an n-joint arm.

x = [p (3, world, m), eta (3, ZYX Euler roll/pitch/yaw, rad), q (n joints, rad),
     p_dot (3, world, m/s), eta_dot (3, rad/s), q_dot (n, rad/s)]
u = [F (3, body frame, N), tau (3, body frame, N m), tau_joints (n, N m)]

With ``attitude="so3"`` the same slots hold the rotation vector phi (R = C exp(phi) about the chart
centre C, :mod:`.so3`) and the BODY angular velocity omega instead of eta and eta_dot.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import InputError

ATTITUDE_FORMS = ("euler", "so3")


@dataclass(frozen=True)
class StateLayout:
    """Index bookkeeping for ``x`` and ``u``; ``n_joints`` is the arm's degree of freedom."""

    n_joints: int
    attitude_form: str = "euler"   # "euler" (the paper's ZYX angles + rates) or "so3" (rotation vector + omega)

    def __post_init__(self):
        if self.attitude_form not in ATTITUDE_FORMS:
            raise InputError("attitude", self.attitude_form, f"must be one of {ATTITUDE_FORMS}")

    @property
    def n_coords(self) -> int:
        """Generalised coordinates: 6 for the base plus one per joint."""
        return 6 + self.n_joints

    @property
    def nx(self) -> int:
        return 2 * self.n_coords

    @property
    def nu(self) -> int:
        return self.n_coords

    @property
    def position(self) -> slice:
        return slice(0, 3)

    @property
    def attitude(self) -> slice:
        return slice(3, 6)

    @property
    def joints(self) -> slice:
        return slice(6, self.n_coords)

    @property
    def coords(self) -> slice:
        return slice(0, self.n_coords)

    @property
    def rates(self) -> slice:
        return slice(self.n_coords, self.nx)

    @property
    def linear_velocity(self) -> slice:
        return slice(self.n_coords, self.n_coords + 3)

    @property
    def attitude_rate(self) -> slice:
        return slice(self.n_coords + 3, self.n_coords + 6)

    @property
    def joint_rates(self) -> slice:
        return slice(self.n_coords + 6, self.nx)

    @property
    def base_states(self) -> np.ndarray:
        """The 12 base states (pose and its rates) that the paper plans."""
        n = self.n_coords
        return np.r_[0:6, n : n + 6]

    @property
    def base_inputs(self) -> np.ndarray:
        return np.arange(6)

    def state_names(self) -> list[str]:
        angles = ["roll", "pitch", "yaw"] if self.attitude_form == "euler" else ["rx", "ry", "rz"]
        coords = ["x", "y", "z", *angles] + [f"q{i + 1}" for i in range(self.n_joints)]
        rates = [f"d{c}" for c in coords]
        if self.attitude_form == "so3":
            rates[3:6] = ["wx", "wy", "wz"]     # body angular velocity
        return coords + rates

    def input_names(self) -> list[str]:
        return ["Fx", "Fy", "Fz", "Tx", "Ty", "Tz"] + [f"tau{i + 1}" for i in range(self.n_joints)]
