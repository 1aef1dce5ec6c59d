"""Any system given as x_dot = f(x, u): a Python callable or a CasADi Function.

Everything downstream (discretisation, LQR, planners, controllers) only needs ``nx``, ``nu``,
``f(x, u)`` and ``jacobians(x, u)``; :class:`~ompl_lqr.model.robot.RobotModel` provides the same.
"""
from __future__ import annotations

from typing import Callable, Protocol, runtime_checkable

import numpy as np

from ..validation import as_array
from ..errors import InputError


@runtime_checkable
class System(Protocol):
    """The interface of a continuous-time system."""

    nx: int
    nu: int

    def f(self, x: np.ndarray, u: np.ndarray) -> np.ndarray: ...

    def jacobians(self, x: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]: ...


class DynamicsFunction:
    """Wrap ``f(x, u) -> x_dot`` (and optionally its Jacobians) as a :class:`System`.

    Without ``jacobians``, a CasADi Function is differentiated by CasADi and a Python callable by
    central finite differences.
    """

    def __init__(self, f: Callable, nx: int, nu: int, jacobians: Callable | None = None, name: str = "system"):
        if int(nx) <= 0 or int(nu) <= 0:
            raise InputError("nx/nu", (nx, nu), "state and input sizes must be positive")
        self.nx, self.nu, self.name = int(nx), int(nu), name
        self._f = f
        self._jac = jacobians
        try:
            import casadi as ca
        except ImportError:  # pragma: no cover - casadi is a dependency
            ca = None
        if ca is not None and isinstance(f, ca.Function):
            self._f = lambda x, u: np.asarray(f(x, u)).ravel()
            if jacobians is None:
                xs, us = ca.MX.sym("x", self.nx), ca.MX.sym("u", self.nu)
                y = f(xs, us)
                jac = ca.Function("f_jacobians", [xs, us], [ca.jacobian(y, xs), ca.jacobian(y, us)])
                self._jac = lambda x, u: tuple(np.asarray(m) for m in jac(x, u))

    @classmethod
    def from_casadi(cls, fun, name: str | None = None) -> "DynamicsFunction":
        """A CasADi ``Function(x, u) -> x_dot``."""
        return cls(fun, fun.size1_in(0), fun.size1_in(1), name=name or fun.name())

    def f(self, x, u) -> np.ndarray:
        x = as_array(x, "x", (self.nx,))
        u = as_array(u, "u", (self.nu,))
        return np.asarray(self._f(x, u), dtype=float).reshape(self.nx)

    def jacobians(self, x, u) -> tuple[np.ndarray, np.ndarray]:
        x = as_array(x, "x", (self.nx,))
        u = as_array(u, "u", (self.nu,))
        if self._jac is not None:
            A, B = self._jac(x, u)
            return np.asarray(A, dtype=float).reshape(self.nx, self.nx), np.asarray(B, dtype=float).reshape(self.nx, self.nu)
        return finite_difference_jacobians(self.f, x, u)


def finite_difference_jacobians(f: Callable, x: np.ndarray, u: np.ndarray, eps: float = 1e-6):
    """Central-difference (A, B) of ``f`` at (x, u): the plain reference for analytical Jacobians."""
    def column(vec, i, fun):
        h = eps * max(1.0, abs(vec[i]))
        up, dn = vec.copy(), vec.copy()
        up[i] += h
        dn[i] -= h
        return (fun(up) - fun(dn)) / (2 * h)

    A = np.column_stack([column(x, i, lambda z: f(z, u)) for i in range(x.size)])
    B = np.column_stack([column(u, i, lambda w: f(x, w)) for i in range(u.size)])
    return A, B
