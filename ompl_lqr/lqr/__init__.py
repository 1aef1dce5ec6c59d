"""The LQR core: the paper's quadratic cost, finite-horizon LTV LQR, infinite-horizon LQR."""
from .cost import QuadraticCost
from .lti import InfiniteHorizonLQR, check_stabilizable, dlqr
from .ltv import LQRSolution, simulate_closed_loop, solve_ltv_lqr

__all__ = ["InfiniteHorizonLQR", "LQRSolution", "QuadraticCost", "check_stabilizable", "dlqr",
           "simulate_closed_loop", "solve_ltv_lqr"]
