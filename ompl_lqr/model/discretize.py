"""Discretisation and linearisation (the paper's Eq. nonlinearequationdis and its appendix).

* :func:`rk4_step`: one RK4 step of the nonlinear model, zero-order hold on u: the one RK4 of the
  package, plain arithmetic, so the same function steps a numpy state, a batch of rows
  (``f`` = a row-wise ``f_batch``) and CasADi symbols (``f`` = a ``casadi.Function`` or SX/MX maths).
* :func:`rk4_jacobians`: the exact Jacobians of that step, chained through its four stages.
* :func:`series_discretization`: the appendix's truncated series A_d = I + hA + h^2A^2/2 + ...
  (order 4 is what RK4 gives on a linear system).
* :func:`zoh_discretization`: the exact zero-order hold (matrix exponential), for comparison.
* :class:`DiscreteModel`: a system + step size with ``step``, ``jacobians`` and ``linearize``.
"""
from __future__ import annotations

from dataclasses import dataclass
from math import factorial

import numpy as np
from scipy.linalg import expm

from ..validation import as_array
from ..errors import InputError


def rk4_step(f, x, u, h: float):
    """x_{k+1} = x_k + h/6 (k1 + 2 k2 + 2 k3 + k4) with u held over the step.

    ``x``/``u``: a state and input (n,), (m,); rows (k, n), (k, m) with a row-wise ``f``; or CasADi
    SX/MX expressions. Only ``+`` and ``*`` are used, so every kind gets the same floating-point
    operations (the paper's Eq. nonlinearequationdis omits h inside the stages; this is the
    classical RK4, x_k + h/2 k1 etc.)."""
    k1 = f(x, u)
    k2 = f(x + 0.5 * h * k1, u)
    k3 = f(x + 0.5 * h * k2, u)
    k4 = f(x + h * k3, u)
    return x + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)


def rk4_jacobians(system, x: np.ndarray, u: np.ndarray, h: float) -> tuple[np.ndarray, np.ndarray]:
    """(A_d, B_d) = d x_{k+1} / d(x_k, u_k) of :func:`rk4_step`, exact (not a series)."""
    n = x.size
    eye = np.eye(n)
    k1 = system.f(x, u)
    A1, B1 = system.jacobians(x, u)
    x2 = x + 0.5 * h * k1
    k2 = system.f(x2, u)
    A2, B2 = system.jacobians(x2, u)
    dk2x, dk2u = A2 @ (eye + 0.5 * h * A1), A2 @ (0.5 * h * B1) + B2
    x3 = x + 0.5 * h * k2
    k3 = system.f(x3, u)
    A3, B3 = system.jacobians(x3, u)
    dk3x, dk3u = A3 @ (eye + 0.5 * h * dk2x), A3 @ (0.5 * h * dk2u) + B3
    x4 = x + h * k3
    A4, B4 = system.jacobians(x4, u)
    dk4x, dk4u = A4 @ (eye + h * dk3x), A4 @ (h * dk3u) + B4
    Ad = eye + (h / 6.0) * (A1 + 2 * dk2x + 2 * dk3x + dk4x)
    Bd = (h / 6.0) * (B1 + 2 * dk2u + 2 * dk3u + dk4u)
    return Ad, Bd


def series_discretization(A: np.ndarray, B: np.ndarray, h: float, order: int = 4) -> tuple[np.ndarray, np.ndarray]:
    """The appendix's Eq. (discretization): A_d = sum_j (hA)^j / j!, B_d = sum_j h^(j+1) A^j / (j+1)! B."""
    if order < 1:
        raise InputError("order", order, "must be >= 1")
    n = A.shape[0]
    Ad, Bsum, power = np.eye(n), np.zeros_like(A), np.eye(n)
    for j in range(order):
        Bsum = Bsum + power * h ** (j + 1) / factorial(j + 1)
        power = power @ A
        Ad = Ad + power * h ** (j + 1) / factorial(j + 1)
    return Ad, Bsum @ B


def zoh_discretization(A: np.ndarray, B: np.ndarray, h: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact zero-order hold: expm([[A, B], [0, 0]] h)."""
    n, m = B.shape
    block = np.zeros((n + m, n + m))
    block[:n, :n], block[:n, n:] = A, B
    E = expm(block * h)
    return E[:n, :n], E[:n, n:]


@dataclass(frozen=True)
class AffineModel:
    """x_{k+1} - xbar_{k+1} ~= A (x_k - xbar_k) + B (u_k - ubar_k) + g: one linearised step.

    ``g`` is the affine term of the paper's Riccati recursion: F(xbar_k, ubar_k) - xbar_{k+1}.
    """

    A: np.ndarray
    B: np.ndarray
    g: np.ndarray


class DiscreteModel:
    """A continuous system with step size ``h`` and a discretisation ``method``.

    ``method`` is ``"rk4"`` (exact Jacobians of the RK4 step), ``"series"`` (the appendix's series
    on the continuous Jacobians) or ``"zoh"`` (matrix exponential). The step itself is always RK4.
    """

    METHODS = ("rk4", "series", "zoh")

    def __init__(self, system, h: float, method: str = "rk4"):
        if not (np.isfinite(h) and h > 0):
            raise InputError("h", h, "step size must be a positive number of seconds")
        if method not in self.METHODS:
            raise InputError("method", method, f"must be one of {self.METHODS}")
        self.system, self.h, self.method = system, float(h), method

    @property
    def nx(self) -> int:
        return self.system.nx

    @property
    def nu(self) -> int:
        return self.system.nu

    def step(self, x, u) -> np.ndarray:
        x = as_array(x, "x", (self.nx,))
        u = as_array(u, "u", (self.nu,))
        return rk4_step(self.system.f, x, u, self.h)

    def rollout(self, x0, us) -> np.ndarray:
        """States x_0..x_N under the input sequence ``us`` (N x nu)."""
        us = as_array(us, "us", (None, self.nu))
        xs = np.empty((us.shape[0] + 1, self.nx))
        xs[0] = as_array(x0, "x0", (self.nx,))
        for k, u in enumerate(us):
            xs[k + 1] = rk4_step(self.system.f, xs[k], u, self.h)
        return xs

    def jacobians(self, x, u) -> tuple[np.ndarray, np.ndarray]:
        x = as_array(x, "x", (self.nx,))
        u = as_array(u, "u", (self.nu,))
        if self.method == "rk4":
            return rk4_jacobians(self.system, x, u, self.h)
        A, B = self.system.jacobians(x, u)
        if self.method == "series":
            return series_discretization(A, B, self.h)
        return zoh_discretization(A, B, self.h)

    def linearize(self, xbar, ubar, xbar_next=None) -> AffineModel:
        """Affine model about (xbar, ubar); ``xbar_next`` defaults to xbar (a fixed operating point)."""
        xbar = as_array(xbar, "xbar", (self.nx,))
        ubar = as_array(ubar, "ubar", (self.nu,))
        A, B = self.jacobians(xbar, ubar)
        nxt = xbar if xbar_next is None else as_array(xbar_next, "xbar_next", (self.nx,))
        return AffineModel(A, B, self.step(xbar, ubar) - nxt)

    def linearize_along(self, xs, us) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """LTV model (A_k, B_k, g_k), k = 0..N-1, along a trajectory xs (N+1 x nx), us (N x nu)."""
        us = as_array(us, "us", (None, self.nu))
        xs = as_array(xs, "xs", (us.shape[0] + 1, self.nx))
        models = [self.linearize(xs[k], us[k], xs[k + 1]) for k in range(us.shape[0])]
        return (np.array([m.A for m in models]), np.array([m.B for m in models]),
                np.array([m.g for m in models]))
