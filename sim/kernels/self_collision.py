"""Self-collision by spatial hashing, the reference's rule, in O(n) per substep.

build_hash: one serial pass computes each mass's integer box (floor, so negative positions bin correctly),
packs it into one key, and counting-sorts the masses by a hash of it into preallocated tables (stable, so each
bucket lists masses in index order). Different boxes may share a bucket; keys are compared, so a hash
collision never creates a false neighbour.

self_collide keeps the reference's sequential rule (masses in index order, each moves at once and later masses
see it) but first screens, at the positions the hash was built from, which masses have any neighbour closer
than 2*thickness, visiting each pair once. A mass that is not flagged, and none of whose candidates has moved
yet, would find nothing: it is skipped exactly. A mass that moves marks the buckets it is a candidate of as
dirty, so every later mass that could see it is evaluated in full. When many masses touch (a folded cloth)
the screen finds most of them and only costs: the caller then turns it off (see screen_worthwhile).
"""
import numpy as np
from numba import njit

KEY_BITS = 21  # per box coordinate: keys are exact for clouds under 2**21 boxes (~100 km) across
KEY_MASK = (1 << KEY_BITS) - 1


@njit(cache=True, error_model="numpy")
def _bucket(ix, iy, iz, mask):
    h = (ix * 73856093) ^ (iy * 19349663) ^ (iz * 83492791)
    return h & mask


@njit(cache=True, error_model="numpy")
def _key(ix, iy, iz):
    return ((ix & KEY_MASK) << (2 * KEY_BITS)) | ((iy & KEY_MASK) << KEY_BITS) | (iz & KEY_MASK)


def screen_worthwhile(n: int, last_moved: int) -> bool:
    """Screen when the last substep moved under 1 in 32 masses."""
    return 32 * last_moved < n


def table_size(n: int) -> int:
    """Buckets for n masses: a power of two >= n (a box holds several masses, so buckets stay short)."""
    return 1 << max(4, int(n - 1).bit_length())


@njit(cache=True, error_model="numpy")
def build_hash(x, box, cells, keys, bucket_of, bucket_start, bucket_items, position):
    """Counting sort of masses by bucket. bucket_start has table_size + 1 entries, table_size a power of 2;
    afterwards bucket b lists bucket_items[bucket_start[b]:bucket_start[b + 1]], and mass i sits at
    bucket_items[position[i]]."""
    n = x.shape[0]
    mask = bucket_start.shape[0] - 2
    bucket_start[:] = 0
    bx, by, bz = box[0], box[1], box[2]
    for i in range(n):  # no stores to shared slots: this loop vectorises
        ix = np.int64(np.floor(x[i, 0] / bx))
        iy = np.int64(np.floor(x[i, 1] / by))
        iz = np.int64(np.floor(x[i, 2] / bz))
        cells[i, 0], cells[i, 1], cells[i, 2] = ix, iy, iz
        keys[i] = _key(ix, iy, iz)
        bucket_of[i] = _bucket(ix, iy, iz, mask)
    for i in range(n):
        bucket_start[bucket_of[i] + 1] += 1
    for b in range(mask + 1):
        bucket_start[b + 1] += bucket_start[b]
    # place each mass at its bucket's next free slot: bucket_start[b] runs ahead, then is shifted back
    for i in range(n):
        b = bucket_of[i]
        e = bucket_start[b]
        bucket_items[e] = i
        position[i] = e
        bucket_start[b] = e + 1
    for b in range(mask, 0, -1):
        bucket_start[b] = bucket_start[b - 1]
    bucket_start[0] = 0


@njit(cache=True, error_model="numpy")
def _screen(x, min_dist2, neighbours, cells, keys, bucket_of, bucket_start, bucket_items, position, flagged):
    """flagged[i] = 1 if some candidate of mass i is closer than 2*thickness now (each pair looked at once)."""
    n = x.shape[0]
    mask = bucket_start.shape[0] - 2
    flagged[:] = 0
    if not neighbours:  # the later masses of i's own box follow it in its bucket
        for i in range(n):
            key = keys[i]
            for e in range(position[i] + 1, bucket_start[bucket_of[i] + 1]):
                j = bucket_items[e]
                if keys[j] != key:
                    continue
                dx = x[i, 0] - x[j, 0]
                dy = x[i, 1] - x[j, 1]
                dz = x[i, 2] - x[j, 2]
                if dx * dx + dy * dy + dz * dz < min_dist2:
                    flagged[i] = 1
                    flagged[j] = 1
        return
    reach = 1
    for i in range(n):
        for ox in range(-reach, reach + 1):
            for oy in range(-reach, reach + 1):
                for oz in range(-reach, reach + 1):
                    cx, cy, cz = cells[i, 0] + ox, cells[i, 1] + oy, cells[i, 2] + oz
                    key = _key(cx, cy, cz)
                    b = bucket_of[i] if reach == 0 else _bucket(cx, cy, cz, mask)
                    for e in range(bucket_start[b], bucket_start[b + 1]):
                        j = bucket_items[e]
                        if j <= i or keys[j] != key:
                            continue
                        dx = x[i, 0] - x[j, 0]
                        dy = x[i, 1] - x[j, 1]
                        dz = x[i, 2] - x[j, 2]
                        if dx * dx + dy * dy + dz * dz < min_dist2:
                            flagged[i] = 1
                            flagged[j] = 1


@njit(cache=True, error_model="numpy")
def self_collide(x, pinned, thickness, substeps, neighbours, cells, keys, bucket_of, bucket_start, bucket_items,
                 position, flagged, dirty, screen):
    """Visit masses in index order; each mass moves at once by the average of the corrections that would put
    it 2*thickness from every closer mass in its box (and, with neighbours, the 26 boxes around), divided by
    the substep count. Later masses see the moved ones. flagged (n,) and dirty (table size,) are uint8
    scratch. screen=False skips the screen and evaluates every mass (the same result: worth it when many
    masses touch, as the last substep tells). Returns the number of masses moved."""
    n = x.shape[0]
    mask = bucket_start.shape[0] - 2
    reach = 1 if neighbours else 0
    min_dist = 2.0 * thickness
    min_dist2 = min_dist * min_dist
    if screen:
        _screen(x, min_dist2, neighbours, cells, keys, bucket_of, bucket_start, bucket_items, position, flagged)
    else:
        flagged[:] = 1
    dirty[:] = 0
    moved = 0
    for i in range(n):
        if pinned[i] or not (flagged[i] or dirty[bucket_of[i]]):
            continue
        cx, cy, cz = 0.0, 0.0, 0.0
        count = 0
        for ox in range(-reach, reach + 1):
            for oy in range(-reach, reach + 1):
                for oz in range(-reach, reach + 1):
                    bx, by, bz = cells[i, 0] + ox, cells[i, 1] + oy, cells[i, 2] + oz
                    key = _key(bx, by, bz)
                    b = bucket_of[i] if reach == 0 else _bucket(bx, by, bz, mask)
                    for e in range(bucket_start[b], bucket_start[b + 1]):
                        j = bucket_items[e]
                        if j == i or keys[j] != key:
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
            # every later mass that has i as a candidate must now be evaluated in full
            for ox in range(-reach, reach + 1):
                for oy in range(-reach, reach + 1):
                    for oz in range(-reach, reach + 1):
                        if reach == 0:
                            dirty[bucket_of[i]] = 1
                        else:
                            dirty[_bucket(cells[i, 0] + ox, cells[i, 1] + oy, cells[i, 2] + oz, mask)] = 1
    return moved
