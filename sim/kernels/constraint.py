"""The Provot (1995) stretch limit: no spring ends a substep longer than 1.1x its rest length.

The reference's pass is sequential in creation order: a fixed spring's new positions are seen by the next
spring. It stays so. Each spring has a slot 6 * owner + direction, monotone in creation order, so the pass
walks the masses in index order and each mass's slots in turn. (A screened walk that visited only springs
over the limit measured no faster at 50x50 and 128x128, even with no spring over it, and was dropped.)

On several threads the rows go as a wavefront (wavefront_share), with the same bytes out. The springs of the
owner at column c of row y touch columns c-2..c+1 of rows y, y-1 and y-2 only. So a block of owners of row y
may run once row y-1 is done REACH columns past the block: every spring the sequential pass runs before the
block and that shares a mass with it is then done, and the row y-1 springs still running share no mass with
it (rows y-2 and earlier are further ahead still). Any two springs that share a mass thus run in creation
order, and the rest commute. Rows are claimed in order by whichever thread is free, and a row waits only for
the one before, which a running thread holds: no thread can wait for itself.
"""
from typing import NamedTuple

import numpy as np
from numba import njit, prange

from sim.kernels.atomics import fetch_add, load_acquire, store_release

MAX_STRETCH = 1.1
SLOTS = 6  # springs a mass can own (sim.kernels.springs.DIRECTIONS)
REACH = 3  # a row's block waits until the row before is done this many columns past the block's end
LINE_GAP = 3  # ... and this many more: the two threads then write no 64-byte cache line both (3 masses: 72 bytes)
COLUMN_BLOCK = 32  # owners a thread runs between two looks at the row before (and one publication of its own)
WAVEFRONT_MIN_WIDTH = 160  # narrower rows take the sequential pass on the threaded loop too (same bytes)
# Measured on captured inputs of the pass (pinned2, 2 threads against the sequential pass, quiet machine, five
# runs): at 128 masses a row 64-owner blocks were 1.15-2.44x slower in every run and 32-owner blocks 0.69-1.52x
# the sequential time (a toss-up: a wavefront moves each row's lines from one core to the other); at 160 the
# 32-owner blocks tied or won (1.0x, 1.37x), at 192 and 256 they won 1.4-1.75x (docs/performance-scale.md)


class StretchTables(NamedTuple):
    partner: np.ndarray  # (6N,) int32: the partner of slot 6*owner + direction, -1 if none or both pinned
    limit: np.ndarray  # (6N,) float64: max_stretch * rest length
    limit2: np.ndarray  # (6N,) float64: limit**2 shrunk by 1e-12, a safe screen before the sqrt
    width: int  # masses a row (the grid's num_width_points)
    progress: np.ndarray  # (rows,) int64: the wavefront's owners done per row
    next_row: np.ndarray  # (1,) int64: the wavefront's next row to claim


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
    return StretchTables(table_partner, limit, limit2, int(num_width_points),
                         np.zeros(n // num_width_points, dtype=np.int64), np.zeros(1, dtype=np.int64))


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
    """Every spring that takes part, in creation order (owner_range over every owner)."""
    return owner_range(x, pinned, partner, limit, limit2, 0, x.shape[0])


@njit(cache=True, error_model="numpy")
def owner_range(x, pinned, partner, limit, limit2, a0, a1):
    """The springs of owners a0..a1-1, in creation order: owner by owner, in slot order. The owner's position
    stays in registers across its springs (a correction updates them and x; its partners are earlier masses,
    so no other spring moves it meanwhile), so a spring loads only its partner, and the pinned flags only when
    it needs a correction. The slot tables are read as (N, 6) so that every index is provably non-negative (no
    wraparound code)."""
    n = x.shape[0]
    partner = partner.reshape((n, SLOTS))
    limit = limit.reshape((n, SLOTS))
    limit2 = limit2.reshape((n, SLOTS))
    corrected = 0
    for a in range(a0, a1):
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
def wavefront_share(x, pinned, partner, limit, limit2, width, progress, next_row):
    """One thread's part of the wavefront (see the module's notes): claim rows in order, run each in blocks
    of COLUMN_BLOCK owners, each once the row before is far enough ahead. Returns the springs corrected."""
    rows = progress.shape[0]
    corrected = 0
    while True:
        row = fetch_add(next_row, 0, 1)
        if row >= rows:
            return corrected
        for b0 in range(0, width, COLUMN_BLOCK):
            b1 = min(b0 + COLUMN_BLOCK, width)
            if row > 0:
                need = min(b1 + REACH + LINE_GAP, width)
                while load_acquire(progress, row - 1) < need:  # the row before's holder is running
                    pass
            corrected += owner_range(x, pinned, partner, limit, limit2, row * width + b0, row * width + b1)
            store_release(progress, row, b1)


@njit(cache=True, error_model="numpy", inline="always")
def stretch_pass_shared(x, pinned, tables, chunks):
    """stretch_pass, as a wavefront of rows on `chunks` threads when chunks > 1 (inlined into a parallel
    function; elsewhere the shares run one after another, the first taking every row): the same result."""
    if chunks <= 1 or tables.width < WAVEFRONT_MIN_WIDTH or tables.progress.shape[0] < 2:
        return plain_pass(x, pinned, tables.partner, tables.limit, tables.limit2)
    partner, limit, limit2, width = tables.partner, tables.limit, tables.limit2, tables.width
    progress, next_row = tables.progress, tables.next_row
    progress[:] = 0
    next_row[0] = 0
    corrected = 0
    for part in prange(chunks):
        corrected += wavefront_share(x=x, pinned=pinned, partner=partner, limit=limit, limit2=limit2, width=width,
                                     progress=progress, next_row=next_row)
    return corrected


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
