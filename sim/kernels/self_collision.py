"""Self-collision by spatial hashing, the reference's rule, in O(n) per substep.

Masses are binned into boxes by a counting sort over a hash of integer box coordinates (stable, so each
bucket lists masses in index order). Different boxes may share a bucket; the exact box coordinates are
compared, so a hash collision never creates a false neighbour.
"""
import numpy as np
from numba import njit, prange


@njit(cache=True)
def _bucket(ix, iy, iz, mask):
    h = (ix * 73856093) ^ (iy * 19349663) ^ (iz * 83492791)
    return h & mask


@njit(parallel=True, cache=True)
def _box_coords(x, box, cells):
    for i in prange(x.shape[0]):
        for c in range(3):
            cells[i, c] = np.int64(np.floor(x[i, c] / box[c]))  # floor: negative positions bin correctly


@njit(cache=True)
def build_hash(x, box, cells, bucket_of, bucket_start, bucket_items):
    """Counting sort of masses by bucket. bucket_start has table_size + 1 entries, table_size a power of 2."""
    _box_coords(x, box, cells)
    mask = bucket_start.shape[0] - 2
    bucket_start[:] = 0
    for i in range(x.shape[0]):
        b = _bucket(cells[i, 0], cells[i, 1], cells[i, 2], mask)
        bucket_of[i] = b
        bucket_start[b + 1] += 1
    for b in range(mask + 1):
        bucket_start[b + 1] += bucket_start[b]
    fill = bucket_start[:-1].copy()
    for i in range(x.shape[0]):
        b = bucket_of[i]
        bucket_items[fill[b]] = i
        fill[b] += 1


@njit(cache=True, fastmath=False)
def self_collide(x, pinned, thickness, substeps, neighbours, cells, bucket_start, bucket_items):
    """Visit masses in index order; each mass moves at once by the average of the corrections that would put
    it 2*thickness from every closer mass in its box (and, with neighbours, the 26 boxes around), divided by
    the substep count. Later masses see the moved ones. Returns the number of masses moved."""
    mask = bucket_start.shape[0] - 2
    reach = 1 if neighbours else 0
    min_dist = 2.0 * thickness
    min_dist2 = min_dist * min_dist
    moved = 0
    for i in range(x.shape[0]):
        if pinned[i]:
            continue
        cx, cy, cz = 0.0, 0.0, 0.0
        count = 0
        for ox in range(-reach, reach + 1):
            for oy in range(-reach, reach + 1):
                for oz in range(-reach, reach + 1):
                    bx, by, bz = cells[i, 0] + ox, cells[i, 1] + oy, cells[i, 2] + oz
                    b = _bucket(bx, by, bz, mask)
                    for e in range(bucket_start[b], bucket_start[b + 1]):
                        j = bucket_items[e]
                        if j == i or cells[j, 0] != bx or cells[j, 1] != by or cells[j, 2] != bz:
                            continue
                        dx = x[i, 0] - x[j, 0]
                        dy = x[i, 1] - x[j, 1]
                        dz = x[i, 2] - x[j, 2]
                        d2 = dx * dx + dy * dy + dz * dz
                        if d2 >= min_dist2 or d2 == 0.0:
                            continue
                        d = np.sqrt(d2)
                        if not d < min_dist:
                            continue
                        gap = min_dist - d
                        cx += dx / d * gap
                        cy += dy / d * gap
                        cz += dz / d * gap
                        count += 1
        if count > 0:
            x[i, 0] += cx / count / substeps
            x[i, 1] += cy / count / substeps
            x[i, 2] += cz / count / substeps
            moved += 1
    return moved
