"""The Provot (1995) stretch limit: no spring ends a substep longer than 1.1x its rest length.

The reference's pass is sequential in creation order: a fixed spring's new positions are seen by the next
spring. It stays so. Each spring has a slot 6 * owner + direction, monotone in creation order, so the pass
walks the masses in index order and each mass's slots in turn. (A screened walk that visited only springs
over the limit measured no faster at 50x50 and 128x128, even with no spring over it, and was dropped.)
"""
from typing import NamedTuple

import numpy as np
from numba import njit

MAX_STRETCH = 1.1
SLOTS = 6  # springs a mass can own (sim.kernels.springs.DIRECTIONS)


class StretchTables(NamedTuple):
    partner: np.ndarray  # (6N,) int32: the partner of slot 6*owner + direction, -1 if none or both pinned
    limit: np.ndarray  # (6N,) float64: max_stretch * rest length
    limit2: np.ndarray  # (6N,) float64: limit**2 shrunk by 1e-12, a safe screen before the sqrt


def stretch_tables(springs, rest, pinned, num_width_points, directions, max_stretch=MAX_STRETCH):
    """Slot tables for limit_stretch from the spring list in creation order (owner, partner)."""
    n = pinned.shape[0]
    owner, partner = springs[:, 0], springs[:, 1]
    oy, ox = np.divmod(owner, num_width_points)
    py, px = np.divmod(partner, num_width_points)
    direction = np.full(owner.shape, -1)
    for d, (dx, dy) in enumerate(directions):
        direction[(px - ox == dx) & (py - oy == dy)] = d
    assert (direction >= 0).all(), "a spring off the grid stencil"
    slot = SLOTS * owner + direction
    assert (np.diff(slot) > 0).all(), "slots must follow creation order"
    active = ~(pinned[owner] & pinned[partner])  # a spring between two pinned masses is never corrected
    table_partner = np.full(SLOTS * n, -1, dtype=np.int32)
    table_partner[slot[active]] = partner[active]
    limit = np.zeros(SLOTS * n)
    limit[slot] = max_stretch * rest
    limit2 = limit * limit * (1.0 - 1e-12)
    return StretchTables(table_partner, limit, limit2)


@njit(cache=True, error_model="numpy")
def _excess(ax, ay, az, bx, by, bz, limit, limit2, a_pinned, b_pinned):
    """The reference's correction of one spring from its ends' coordinates (scalars: a helper taking arrays
    costs reference counting per call, more than the spring). Returns (over, ux, uy, uz, step): a free end
    moves by step along u = unit(a - b), a toward b and b toward a; the whole excess when the other end is
    pinned, half of it otherwise."""
    dx = ax - bx
    dy = ay - by
    dz = az - bz
    length2 = dx * dx + dy * dy + dz * dz
    if length2 <= limit2:
        return False, 0.0, 0.0, 0.0, 0.0
    length = np.sqrt(length2)
    if not length > limit:
        return False, 0.0, 0.0, 0.0, 0.0
    excess = length - limit
    step = excess if (a_pinned or b_pinned) else 0.5 * excess
    return True, dx / length, dy / length, dz / length, step


@njit(cache=True, error_model="numpy")
def plain_pass(x, pinned, partner, limit, limit2):
    """Every spring that takes part, in creation order: owner by owner, in slot order. The owner's position
    stays in registers across its springs (a correction updates them and x; its partners are earlier masses,
    so no other spring moves it meanwhile), so a spring loads only its partner, and the pinned flags only when
    it needs a correction. The slot tables are read as (N, 6) so that every index is provably non-negative (no
    wraparound code)."""
    n = x.shape[0]
    partner = partner.reshape((n, SLOTS))
    limit = limit.reshape((n, SLOTS))
    limit2 = limit2.reshape((n, SLOTS))
    corrected = 0
    for a in range(n):
        ax, ay, az = x[a, 0], x[a, 1], x[a, 2]
        for d in range(SLOTS):
            b = partner[a, d]
            if b < 0:
                continue
            bx, by, bz = x[b, 0], x[b, 1], x[b, 2]
            dx = ax - bx
            dy = ay - by
            dz = az - bz
            if dx * dx + dy * dy + dz * dz <= limit2[a, d]:  # the common case, before _excess's arguments
                continue
            pa, pb = pinned[a], pinned[b]
            over, ux, uy, uz, step = _excess(ax, ay, az, bx, by, bz, limit[a, d], limit2[a, d], pa, pb)
            if not over:
                continue
            if not pa:
                ax -= ux * step
                ay -= uy * step
                az -= uz * step
                x[a, 0], x[a, 1], x[a, 2] = ax, ay, az
            if not pb:
                x[b, 0] = bx + ux * step
                x[b, 1] = by + uy * step
                x[b, 2] = bz + uz * step
            corrected += 1
    return corrected


@njit(cache=True, error_model="numpy")
def stretch_pass(x, pinned, tables):
    """The sequential pass in creation order over StretchTables. Split the excess half and half, give it all
    to the free end when one end is pinned. Returns the number of springs corrected."""
    return plain_pass(x, pinned, tables.partner, tables.limit, tables.limit2)


@njit(cache=True, error_model="numpy")
def limit_stretch(x, springs, rest, pinned, max_stretch):
    """The same pass over any spring list (owner, partner) in its order, with limits max_stretch * rest:
    for callers without StretchTables. Returns the number of springs corrected."""
    corrected = 0
    for s in range(springs.shape[0]):
        a, b = springs[s, 0], springs[s, 1]
        pa, pb = pinned[a], pinned[b]
        if pa and pb:
            continue
        limit = max_stretch * rest[s]
        over, ux, uy, uz, step = _excess(x[a, 0], x[a, 1], x[a, 2], x[b, 0], x[b, 1], x[b, 2], limit,
                                         limit * limit * (1.0 - 1e-12), pa, pb)
        if not over:
            continue
        if not pa:
            x[a, 0] -= ux * step
            x[a, 1] -= uy * step
            x[a, 2] -= uz * step
        if not pb:
            x[b, 0] += ux * step
            x[b, 1] += uy * step
            x[b, 2] += uz * step
        corrected += 1
    return corrected
