"""The Provot (1995) stretch limit: no spring ends a substep longer than 1.1x its rest length.

The reference's pass is sequential in creation order: a fixed spring's new positions are seen by the next
spring. It stays so, but most springs are within the limit and are only looked at: each spring has a slot
6 * owner + direction (monotone in creation order), a screen marks the slots over the limit at the pass's
starting positions in a per-mass bit mask, and the sequential walk visits only marked slots. When a spring
moves a mass, every later spring at that mass is marked too, so a spring that is never visited had both ends
untouched and was within the limit: skipping it is exactly what the reference does with it. The plain pass
(owner by owner, the owner's position held in registers) measured as fast as the screen with no spring over
the limit and faster with any (at 50x50 and 128x128), so the solver runs it; the screened walk stays as an
exact alternative (stretch_pass's `screen`), tested against it.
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
    incident_start: np.ndarray  # (N + 1,) int32: CSR over masses of ...
    incident: np.ndarray  # int32: ... the slots of the springs at each mass, ascending
    pending: np.ndarray  # (N,) uint8 scratch: bit d of mass k marks slot 6k + d for a visit
    offsets: np.ndarray  # (6,) int64: partner index - owner index of each direction (all negative)
    screen2: np.ndarray  # (6, N) float64: limit2 by direction and owner, inf where no spring takes part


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
    ends = np.concatenate([owner[active], partner[active]])
    slots = np.concatenate([slot[active], slot[active]])
    order = np.lexsort((slots, ends))
    incident_start = np.zeros(n + 1, dtype=np.int32)
    np.add.at(incident_start, ends + 1, 1)
    offsets = np.array([dy * num_width_points + dx for dx, dy in directions], dtype=np.int64)
    assert (offsets < 0).all()
    screen2 = np.where(table_partner >= 0, limit2, np.inf).reshape(n, SLOTS).T.copy()
    return StretchTables(table_partner, limit, limit2, np.cumsum(incident_start).astype(np.int32),
                         slots[order].astype(np.int32), np.zeros(n, dtype=np.uint8), offsets, screen2)


@njit(cache=True, error_model="numpy")
def _screen_direction(owners, partners, screen2, bit, pending):
    """pending[t] |= bit where |owners[t] - partners[t]|^2 > screen2[t]: one direction, vectorised."""
    for t in range(pending.shape[0]):
        dx = owners[t, 0] - partners[t, 0]
        dy = owners[t, 1] - partners[t, 1]
        dz = owners[t, 2] - partners[t, 2]
        over = dx * dx + dy * dy + dz * dz > screen2[t]
        pending[t] |= bit if over else np.uint8(0)


@njit(cache=True, error_model="numpy")
def _mark_later(mass, slot, incident_start, incident, pending):
    for e in range(incident_start[mass], incident_start[mass + 1]):
        t = incident[e]
        if t > slot:
            pending[t // SLOTS] |= np.uint8(1 << (t % SLOTS))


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
    so no other spring moves it meanwhile), so a spring loads only its partner, and the pinned flags only when it needs a correction.
    The slot tables are read as (N, 6) so that every index is provably non-negative (no wraparound code)."""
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
def screened_pass(x, pinned, partner, limit, limit2, incident_start, incident, pending, offsets, screen2):
    """The same as plain_pass, visiting only the slots the screen and later corrections mark."""
    n = x.shape[0]
    pending[:] = 0
    for d in range(SLOTS):  # screen: which slots start over the limit
        first = -offsets[d]  # the first owner whose partner exists
        _screen_direction(x[first:], x[:n - first], screen2[d, first:], np.uint8(1 << d), pending[first:])
    corrected = 0
    for a in range(n):
        while pending[a] != 0:
            bits = pending[a]
            d = 0
            while not (bits >> d) & 1:
                d += 1
            pending[a] = bits & (bits - 1)
            s = SLOTS * a + d
            b = partner[s]
            pa, pb = pinned[a], pinned[b]
            over, ux, uy, uz, step = _excess(x[a, 0], x[a, 1], x[a, 2], x[b, 0], x[b, 1], x[b, 2], limit[s],
                                             limit2[s], pa, pb)
            if not over:
                continue
            if not pa:
                x[a, 0] -= ux * step
                x[a, 1] -= uy * step
                x[a, 2] -= uz * step
                _mark_later(a, s, incident_start, incident, pending)
            if not pb:
                x[b, 0] += ux * step
                x[b, 1] += uy * step
                x[b, 2] += uz * step
                _mark_later(b, s, incident_start, incident, pending)
            corrected += 1
    return corrected


@njit(cache=True, error_model="numpy")
def stretch_pass(x, pinned, tables, screen):
    """The sequential pass in creation order over StretchTables, screened or plain (the same result).
    Split the excess half and half, give it all to the free end when one end is pinned. Returns the number
    of springs corrected."""
    if screen:
        return screened_pass(x, pinned, tables.partner, tables.limit, tables.limit2, tables.incident_start,
                             tables.incident, tables.pending, tables.offsets, tables.screen2)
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
