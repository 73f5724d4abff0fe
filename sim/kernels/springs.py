"""Hooke springs and the damped Verlet update as grid stencils.

Every spring of a kind links a mass to the partner at one fixed grid offset, so a kind's springs form a
2-D array over the grid. Two parallel passes over rows, with contiguous inner loops the compiler vectorises:
  1. each direction's spring force, F = ks (|d| - rest) d / |d| with d = x_owner - x_partner;
  2. per mass, gravity minus the forces of the springs it owns plus those of the springs it is partner of,
     then the Verlet step into a separate output state (no write races, state_in intact).
"""
import numpy as np
from numba import njit, prange

# (dx, dy) from owner to partner, in the reference's creation order per mass:
# structural left, structural above, shearing upper-left, shearing upper-right, bending two left, two above.
DIRECTIONS = np.array([(-1, 0), (0, -1), (-1, -1), (1, -1), (-2, 0), (0, -2)], dtype=np.int64)


@njit(parallel=True, cache=True)
def to_planes(x, nw, nh, planes):
    """(N, 3) positions -> planes[c, y, x], so a grid row of one coordinate is contiguous."""
    for j in prange(nh):
        for i in range(nw):
            k = j * nw + i
            planes[0, j, i] = x[k, 0]
            planes[1, j, i] = x[k, 1]
            planes[2, j, i] = x[k, 2]


@njit(parallel=True, cache=True)
def _direction_rows(p, rest, k, ox, oy, out):
    """One direction's forces over the grid, as one vectorised sweep with no branch: a mass with no spring
    this way has rest = 0 and gets exactly zero, whatever its clamped partner index points at.
    (Numba drops negative-index checks only for a loop from a literal 0; prange's index is unsigned.)"""
    nh, nw = p.shape[1], p.shape[2]
    for j in prange(nh):
        jb = max(np.int64(j) + oy, 0)
        for i in range(nw):
            ib = min(max(i + ox, 0), nw - 1)
            dx = p[0, j, i] - p[0, jb, ib]
            dy = p[1, j, i] - p[1, jb, ib]
            dz = p[2, j, i] - p[2, jb, ib]
            length = np.sqrt(dx * dx + dy * dy + dz * dz)
            r = rest[j, i]
            f = k * (length - r) / length if r > 0.0 else 0.0
            out[0, j, i] = f * dx
            out[1, j, i] = f * dy
            out[2, j, i] = f * dz


def direction_forces(p, active, rest, ks, force):
    """force[d, c, y, x] = spring force of the direction-d spring owned by mass (x, y); 0 where none."""
    for d in range(DIRECTIONS.shape[0]):
        if active[d]:
            _direction_rows(p, rest[d], ks[d], DIRECTIONS[d, 0], DIRECTIONS[d, 1], force[d])


@njit(parallel=True, cache=True)
def verlet_stencil(x, x_last, pinned, external, force, active, mass, keep, dt, total, x_out, x_last_out):
    """Sum each mass's forces from the direction arrays and take a damped Verlet step:
    x' = x + keep (x - x_last) + f / m * dt * dt (the reference's order of operations).
    A mass feels minus the force of each spring it owns and plus that of each spring it is partner of.
    total[c, y, x] is scratch for the summed force; rows are summed in contiguous, vectorised sweeps."""
    nh, nw = force.shape[2], force.shape[3]
    for j in prange(nh):
        jj = np.int64(j)
        for c in range(3):
            for i in range(nw):
                total[c, j, i] = external[c]
            for d in range(DIRECTIONS.shape[0]):
                if not active[d]:
                    continue
                ox, oy = DIRECTIONS[d, 0], DIRECTIONS[d, 1]
                jo = jj - oy  # the owners whose partner sits in row j
                row_ok = jo < nh
                jo = min(jo, nh - 1)
                for i in range(nw):
                    io = i - ox
                    ok = row_ok & (io >= 0) & (io < nw)
                    io = min(max(io, 0), nw - 1)
                    partner_term = force[d, c, jo, io] if ok else 0.0
                    total[c, j, i] += partner_term - force[d, c, j, i]
        for i in range(nw):
            k = jj * nw + i
            if pinned[k]:
                for c in range(3):
                    x_out[k, c] = x[k, c]
                    x_last_out[k, c] = x_last[k, c]
            else:
                for c in range(3):
                    xc = x[k, c]
                    x_out[k, c] = xc + keep * (xc - x_last[k, c]) + total[c, j, i] / mass * dt * dt
                    x_last_out[k, c] = xc
