"""The materialised linear closed-loop steer (the implementation before planning/linear_steer.py):
the plain reference the fast steer is checked against. Every rollout's states, inputs and costs
are computed for every step, then masked at the reach step."""
import numpy as np

from ompl_lqr.planning.steering import SteerBatch


def steer_linear_dense(space, X0, targets, entries, max_steps: int | None = None) -> SteerBatch:
    """m steers on the LINEAR closed loop about each target in one einsum: with dx = x - target,
    u = K dx and the model linearised at the operating point x_op (at rest),
    dx_{k+1} = A_cl dx_k + g, g = (A - I)(target - x_op) (nonzero when the target moves), so
    dx_k = A_cl^k dx_0 + G_k g. entries[i] is the :class:`~.local_lqr.LinearEntry` id of target i
    (one id for all). A steer reaches its target at the first k with V_k <= reach_tolerance V_0
    (end state := target; only rest targets can be reached); cost = the stage-cost sum over the
    taken steps (= V_0 - V_k for a rest target); ``within_limits``: every input inside limits."""
    nx = space.nx
    X = np.array(X0, float, ndmin=2)
    T = np.asarray(targets, float).reshape(X.shape)
    m = X.shape[0]
    N = space.steer_steps if max_steps is None else int(max_steps)
    ids = np.broadcast_to(np.asarray(entries, int), (m,))
    dx0 = X - T
    if np.all(ids == ids[0]):
        ent = space.entry(int(ids[0]))
        if ent.Phi.shape[0] <= N:
            raise ValueError(f"max_steps {N} exceeds the precomputed horizon")
        g = (T - ent.x_op) @ (ent.A - np.eye(nx)).T       # drift of a target that moves
        # (k, d, d) @ (d, m) -> (k, d, m): plain matmuls (BLAS), not multi-operand einsum
        dX = (np.matmul(ent.Phi[: N + 1], dx0.T) + np.matmul(ent.G[: N + 1], g.T)).transpose(2, 0, 1)
        K = np.broadcast_to(ent.K, (m,) + ent.K.shape)
        S = np.broadcast_to(ent.S, (m,) + ent.S.shape)
    else:
        ents = [space.entry(int(i)) for i in ids]
        g = np.stack([(T[j] - e.x_op) @ (e.A - np.eye(nx)).T for j, e in enumerate(ents)])
        dX = (np.matmul(np.stack([e.Phi[: N + 1] for e in ents]), dx0[:, None, :, None])
              + np.matmul(np.stack([e.G[: N + 1] for e in ents]), g[:, None, :, None]))[..., 0]
        K = np.stack([e.K for e in ents])
        S = np.stack([e.S for e in ents])
    U = np.matmul(dX[:, :N], np.swapaxes(K, 1, 2))
    V = 0.5 * (np.matmul(dX, S) * dX).sum(axis=2)
    tol = space.reach_tolerance * np.maximum(V[:, 0], 1e-12)
    hit = V <= tol[:, None]
    reached = hit.any(axis=1)
    steps = np.where(reached, np.argmax(hit, axis=1), N)
    k = np.arange(N + 1)
    after = k[None, :] >= steps[:, None]                      # (m, N+1): at/after the end
    end = np.where(reached[:, None], 0.0, dX[np.arange(m), steps])
    dX = np.where(after[:, :, None], end[:, None, :], dX)
    U = np.where(after[:, :N, None], 0.0, U)
    within = np.all((U >= space.u_low) & (U <= space.u_high), axis=(1, 2))
    live = ~after[:, :N]
    cost = 0.5 * (((dX[:, :N] @ space.Q) * dX[:, :N]).sum(axis=2) + ((U @ space.R) * U).sum(axis=2))
    cost = np.where(live, cost, 0.0).sum(axis=1)
    return SteerBatch(T[:, None, :] + dX, U, steps, cost, reached, within)


