"""Per-frame measurements: kinetic energy, spring strain, and a health check for divergence.

One thread each: they take microseconds at 50x50 and under a millisecond at 256x256, while a parallel launch
on a busy machine waits for the scheduler (each frame's two launches cost 13 ms with the other core busy), and
a sum on one thread has one order, whatever the thread count."""
import numpy as np
from numba import njit


@njit(cache=True)
def kinetic_energy(x, x_last, mass, dt):
    """Sum of m |v|^2 / 2 with Verlet's velocity (x - x_last) / dt."""
    total = 0.0
    for i in range(x.shape[0]):
        vx = (x[i, 0] - x_last[i, 0]) / dt
        vy = (x[i, 1] - x_last[i, 1]) / dt
        vz = (x[i, 2] - x_last[i, 2]) / dt
        total += 0.5 * mass * (vx * vx + vy * vy + vz * vz)
    return total


@njit(cache=True)
def max_strain(x, springs, rest):
    """Largest |x_a - x_b| / rest - 1 over all springs."""
    worst = -1.0
    for s in range(springs.shape[0]):
        a, b = springs[s, 0], springs[s, 1]
        d = np.sqrt((x[a, 0] - x[b, 0]) ** 2 + (x[a, 1] - x[b, 1]) ** 2 + (x[a, 2] - x[b, 2]) ** 2)
        worst = max(worst, d / rest[s] - 1.0)
    return worst


@njit(cache=True)
def farthest_from(x, centre):
    """Largest distance of a mass from centre; inf when any coordinate is not finite."""
    worst = 0.0
    for i in range(x.shape[0]):
        d2 = 0.0
        for c in range(3):
            v = x[i, c]
            if not np.isfinite(v):
                return np.inf
            d2 += (v - centre[c]) ** 2
        worst = max(worst, d2)
    return np.sqrt(worst)
