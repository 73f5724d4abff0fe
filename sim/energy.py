"""Total mechanical energy of a state: kinetic + gravitational + spring, to measure integrators' drift."""
from __future__ import annotations

import numpy as np
from numba import njit

from sim.kernels.diagnostics import kinetic_energy


@njit(cache=True)
def spring_energy(x, springs, rest, ks):
    total = 0.0
    for s in range(springs.shape[0]):
        a, b = springs[s, 0], springs[s, 1]
        d = np.sqrt((x[a, 0] - x[b, 0]) ** 2 + (x[a, 1] - x[b, 1]) ** 2 + (x[a, 2] - x[b, 2]) ** 2)
        total += 0.5 * ks[s] * (d - rest[s]) ** 2
    return total


def total_energy(model, state) -> float:
    """Joules; velocity from (x - x_last) / dt as every integrator here leaves it. Disabled springs hold none."""
    x = state.positions
    kinetic = kinetic_energy(x, state.last_positions, model.mass, model.dt)
    gravitational = -model.mass * float((x @ model.gravity).sum())
    return float(kinetic + gravitational + spring_energy(x, model.springs, model.rest_lengths, model.spring_ks))
