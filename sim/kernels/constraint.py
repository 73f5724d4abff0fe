"""The Provot (1995) stretch limit: no spring ends a substep longer than 1.1x its rest length."""
import numpy as np
from numba import njit

MAX_STRETCH = 1.1


@njit(cache=True, fastmath=False)
def limit_stretch(x, springs, rest, pinned, max_stretch):
    """Sequential pass in creation order, as the reference: a fixed spring's new positions are seen by the
    next spring. Split the excess half and half, give it all to the free end when one end is pinned.
    Returns the number of springs corrected. Squared lengths screen out the many springs within the limit."""
    corrected = 0
    for s in range(springs.shape[0]):
        a, b = springs[s, 0], springs[s, 1]
        pa, pb = pinned[a], pinned[b]
        if pa and pb:
            continue
        dx = x[a, 0] - x[b, 0]
        dy = x[a, 1] - x[b, 1]
        dz = x[a, 2] - x[b, 2]
        limit = max_stretch * rest[s]
        length2 = dx * dx + dy * dy + dz * dz
        if length2 <= limit * limit * (1.0 - 1e-12):
            continue
        length = np.sqrt(length2)
        if not length > limit:
            continue
        excess = length - limit
        ux, uy, uz = dx / length, dy / length, dz / length
        if pa:  # all the correction to b, pulled toward a
            x[b, 0] += ux * excess
            x[b, 1] += uy * excess
            x[b, 2] += uz * excess
        elif pb:
            x[a, 0] -= ux * excess
            x[a, 1] -= uy * excess
            x[a, 2] -= uz * excess
        else:
            h = 0.5 * excess
            x[a, 0] -= ux * h
            x[a, 1] -= uy * h
            x[a, 2] -= uz * h
            x[b, 0] += ux * h
            x[b, 1] += uy * h
            x[b, 2] += uz * h
        corrected += 1
    return corrected
