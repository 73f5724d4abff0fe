"""Hooke springs and the damped Verlet update, as two parallel passes with no write races."""
import numpy as np
from numba import njit, prange


@njit(parallel=True, fastmath=False, cache=True)
def spring_forces(x, springs, force_springs, rest, ks, out):
    """out[k] = force of force-spring k on its partner end: ks (|d| - rest) d/|d|, d = x[owner] - x[partner]."""
    for k in prange(force_springs.shape[0]):
        s = force_springs[k]
        a, b = springs[s, 0], springs[s, 1]
        dx = x[a, 0] - x[b, 0]
        dy = x[a, 1] - x[b, 1]
        dz = x[a, 2] - x[b, 2]
        length = np.sqrt(dx * dx + dy * dy + dz * dz)
        f = ks[s] * (length - rest[s])
        inv = 1.0 / length if length > 0.0 else 0.0
        out[k, 0] = f * (dx * inv)
        out[k, 1] = f * (dy * inv)
        out[k, 2] = f * (dz * inv)


@njit(parallel=True, fastmath=False, cache=True)
def gather_forces(external, spring_force, start, slot, sign, out):
    """Per mass: external force plus its incident springs in creation order (the reference's summation order)."""
    n = out.shape[0]
    for i in prange(n):
        fx, fy, fz = external[0], external[1], external[2]
        for e in range(start[i], start[i + 1]):
            k, sg = slot[e], sign[e]
            fx += sg * spring_force[k, 0]
            fy += sg * spring_force[k, 1]
            fz += sg * spring_force[k, 2]
        out[i, 0], out[i, 1], out[i, 2] = fx, fy, fz


@njit(parallel=True, fastmath=False, cache=True)
def verlet_gather(x, x_last, pinned, external, spring_force, start, slot, sign,
                  mass, keep, dt, x_out, x_last_out):
    """Gather each mass's force and take one damped Verlet step: x' = x + keep (x - x_last) + f/m dt^2.

    Writes a separate output state, so the pass is race free and a solver can keep state_in intact."""
    n = x.shape[0]
    for i in prange(n):
        if pinned[i]:
            for c in range(3):
                x_out[i, c] = x[i, c]
                x_last_out[i, c] = x_last[i, c]
            continue
        fx, fy, fz = external[0], external[1], external[2]
        for e in range(start[i], start[i + 1]):
            k, sg = slot[e], sign[e]
            fx += sg * spring_force[k, 0]
            fy += sg * spring_force[k, 1]
            fz += sg * spring_force[k, 2]
        # Same order of operations as the reference: x + keep (x - x_last) + f / m * dt * dt.
        x0, x1, x2 = x[i, 0], x[i, 1], x[i, 2]
        x_out[i, 0] = x0 + keep * (x0 - x_last[i, 0]) + fx / mass * dt * dt
        x_out[i, 1] = x1 + keep * (x1 - x_last[i, 1]) + fy / mass * dt * dt
        x_out[i, 2] = x2 + keep * (x2 - x_last[i, 2]) + fz / mass * dt * dt
        x_last_out[i, 0], x_last_out[i, 1], x_last_out[i, 2] = x0, x1, x2
