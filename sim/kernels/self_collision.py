"""Self-collision by spatial hashing, the reference's rule, in O(n) per substep.

build_hash: each mass's integer box (floor, so negative positions bin correctly), packed into one key (on
the threads, a range of masses each), then one serial counting sort of the masses by a hash of it into
preallocated tables (stable, so each bucket lists masses in index order). Different boxes may share a bucket;
keys are compared, so a hash collision never creates a false neighbour.

The reference's rule visits masses in index order and each moves at once, so later masses see it. With only
its own box looked at, a mass reads and moves nothing outside that box: boxes are independent and only the
order inside each matters. sim.kernels.own_box therefore lays the buckets out side by side and moves the first
mass of many buckets at once, then the second, ...: each sum in the reference's index order, the same result
bit for bit as the mass-by-mass walk, with the square roots and divisions vectorised. Buckets share no mass,
so threads can take a share each.

With "neighbours" a mass also sees the 26 boxes around, so the global index order matters: neighbour_pass
keeps the mass-by-mass walk, but first screens, at the positions the hash was built from, which masses have any
neighbour closer than 2*thickness, visiting each pair once. A mass that is not flagged, and none of whose
candidates has moved yet, would find nothing: it is skipped exactly. A mass that moves marks the buckets it is
a candidate of as dirty, so every later mass that could see it is evaluated in full. When many masses touch
(a folded cloth) the screen finds most of them and only costs: the caller then turns it off (see
screen_worthwhile).
"""
from typing import NamedTuple

import numpy as np
from numba import njit, prange

from sim.kernels.bucket_walk import own_box_runs, run_work, split_runs
from sim.kernels.own_box import (LevelTables, averaged, copy_runs, count_sizes, level_share, level_tables,
                                 levels_worthwhile, plan_layout, push, screen_levels, write_back)

KEY_BITS = 21  # per box coordinate: keys are exact for clouds under 2**21 boxes (~100 km) across
KEY_MASK = (1 << KEY_BITS) - 1
LEVELS_MIN_MASSES = 56 * 56  # below, the own-box pass goes bucket by bucket (sim.kernels.bucket_walk): at 50²
# pinned2's spacing exceeds 2 * thickness, few masses push and the layout's copy costs more than it saves (1.16x
# slower where taken); at 56², 64² and 80², wherever levels_worthwhile takes it, 1.33-1.50x faster than the walk
THREADED_HASH_MIN_MASSES = 96 * 96  # below, the boxes are found on one thread even in the threaded loop


@njit(cache=True, error_model="numpy")
def _bucket(ix, iy, iz, mask):
    """Boxes side by side along x get buckets side by side: the masses of neighbouring boxes are neighbours in
    memory too, so a pass over the table reads the positions nearly in order. (Which boxes share a bucket
    changes no result: keys are compared.)"""
    h = ix + iy * 2654435761 + iz * 2246822519  # large odd multipliers: other rows and layers spread out
    return h & mask


@njit(cache=True, error_model="numpy")
def _key(ix, iy, iz):
    return ((ix & KEY_MASK) << (2 * KEY_BITS)) | ((iy & KEY_MASK) << KEY_BITS) | (iz & KEY_MASK)


@njit(cache=True, error_model="numpy", inline="always")
def screen_worthwhile(n, last_moved):
    """("neighbours" only) Screen when the last substep moved under 1 in 32 masses."""
    return 32 * last_moved < n


def table_size(n: int) -> int:
    """Buckets for n masses: a power of two >= n (a box holds several masses, so buckets stay short)."""
    return 1 << max(4, int(n - 1).bit_length())


class HashTables(NamedTuple):
    """The hash's preallocated tables and scratch, for n masses and a table of B buckets."""
    cells: np.ndarray  # (n, 3) int64: each mass's box
    keys: np.ndarray  # (n,) int64: the box packed into one key
    bucket_of: np.ndarray  # (n,) int64
    bucket_start: np.ndarray  # (B + 1,) int64
    bucket_items: np.ndarray  # (n,) int64: masses by bucket, index order within one
    runs: np.ndarray  # (n + 1,) int64: the non-empty buckets
    levels_on: bool  # the own-box pass in the level layout (sim.kernels.own_box) where it pays, else bucket by
    # bucket always
    local: np.ndarray  # (3, n) bucket by bucket (sim.kernels.bucket_walk): positions, keys, candidate flags
    local_keys: np.ndarray  # (n,) int64
    local_hits: np.ndarray  # (n,) int64
    work: np.ndarray  # (n + 1,) int64: the runs' cumulative pair work
    flagged: np.ndarray  # (n,) uint8: the "neighbours" screen
    dirty: np.ndarray  # (B,) uint8
    last_moved: np.ndarray  # (1,) int64: masses the last pass moved, whether the next one screens
    levels: LevelTables  # the own-box pass's level-major layout (sim.kernels.own_box)


def hash_tables(n: int, buckets: int | None = None, levels: bool | None = None) -> HashTables:
    """Tables for n masses; `buckets` (default table_size(n), a power of two) only for tests of shared buckets;
    levels: the own-box pass's layout (default: the level layout from LEVELS_MIN_MASSES masses on)."""
    table = table_size(n) if buckets is None else buckets
    levels = n >= LEVELS_MIN_MASSES if levels is None else bool(levels)
    return HashTables(cells=np.zeros((n, 3), dtype=np.int64), keys=np.zeros(n, dtype=np.int64),
                      bucket_of=np.zeros(n, dtype=np.int64), bucket_start=np.zeros(table + 1, dtype=np.int64),
                      bucket_items=np.zeros(n, dtype=np.int64), runs=np.zeros(n + 1, dtype=np.int64),
                      levels_on=levels, local=np.zeros((3, n)), local_keys=np.zeros(n, dtype=np.int64),
                      local_hits=np.zeros(n, dtype=np.int64), work=np.zeros(n + 1, dtype=np.int64),
                      flagged=np.zeros(n, dtype=np.uint8), dirty=np.zeros(table, dtype=np.uint8),
                      last_moved=np.zeros(1, dtype=np.int64),
                      levels=level_tables(n if levels else 1))


class SelfCollisionArgs(NamedTuple):
    """What a self-collision pass reads, built once by sim.corrections.Corrections."""
    on: bool  # False: the pass is skipped (tables is then a 1-mass placeholder that keeps the kernels' types)
    neighbours: bool  # SelfCollision.NEIGHBOURS: the 27 boxes around; else the reference's own box
    box: np.ndarray  # (3,) the hash's box size
    thickness: float  # masses closer than 2 * thickness push apart
    substeps: float  # a push is divided by the substep count, as in the reference
    tables: HashTables


@njit(cache=True, error_model="numpy")
def hash_cells(x, box, cells, keys, bucket_of, mask, i0, i1):
    """Each mass i0..i1-1's box, key and bucket: independent per mass, so threads can take a range each (its
    three divisions are most of the hash's cost)."""
    bx, by, bz = box[0], box[1], box[2]
    for i in range(i0, i1):
        ix = np.int64(np.floor(x[i, 0] / bx))
        iy = np.int64(np.floor(x[i, 1] / by))
        iz = np.int64(np.floor(x[i, 2] / bz))
        cells[i, 0], cells[i, 1], cells[i, 2] = ix, iy, iz
        keys[i] = _key(ix, iy, iz)
        bucket_of[i] = _bucket(ix, iy, iz, mask)


@njit(cache=True, error_model="numpy")
def sort_buckets(bucket_of, bucket_start, bucket_items):
    """Counting sort of masses by bucket. bucket_start has table_size + 1 entries, table_size a power of 2;
    afterwards bucket b lists bucket_items[bucket_start[b]:bucket_start[b + 1]], in index order."""
    n = bucket_of.shape[0]
    mask = bucket_start.shape[0] - 2
    bucket_start[:] = 0
    for i in range(n):
        bucket_start[bucket_of[i]] += 1
    total = 0
    for b in range(mask + 1):  # now bucket_start[b] is where bucket b ends (a running sum in a register: no
        total += bucket_start[b]  # store-to-load wait per bucket)
        bucket_start[b] = total
    for i in range(n - 1, -1, -1):  # filled from each bucket's end, last mass first: index order, and
        b = bucket_of[i]  # bucket_start[b] ends where the bucket starts
        e = bucket_start[b] - 1
        bucket_items[e] = i
        bucket_start[b] = e
    bucket_start[mask + 1] = n


@njit(cache=True, error_model="numpy")
def build_hash(x, box, cells, keys, bucket_of, bucket_start, bucket_items):
    """The hash of x on one thread: hash_cells, then sort_buckets."""
    hash_cells(x, box, cells, keys, bucket_of, bucket_start.shape[0] - 2, 0, x.shape[0])
    sort_buckets(bucket_of, bucket_start, bucket_items)


@njit(cache=True, error_model="numpy")
def bucket_runs(bucket_of, bucket_start, bucket_items, runs):
    """The non-empty buckets in table order: run r holds bucket_items[runs[r]:runs[r + 1]]. Returns the run
    count."""
    n = bucket_items.shape[0]
    r = 0
    start = 0
    while start < n:
        end = bucket_start[bucket_of[bucket_items[start]] + 1]
        runs[r] = start
        r += 1
        start = end
    runs[r] = n
    return r


@njit(cache=True, error_model="numpy")
def _screen(x, min_dist2, cells, keys, bucket_of, bucket_start, bucket_items, flagged):
    """flagged[i] = 1 if some mass in the 27 boxes around i is closer than 2*thickness now (each pair once)."""
    n = x.shape[0]
    mask = bucket_start.shape[0] - 2
    flagged[:] = 0
    for i in range(n):
        for ox in range(-1, 2):
            for oy in range(-1, 2):
                for oz in range(-1, 2):
                    cx, cy, cz = cells[i, 0] + ox, cells[i, 1] + oy, cells[i, 2] + oz
                    key = _key(cx, cy, cz)
                    b = _bucket(cx, cy, cz, mask)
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
def neighbour_pass(x, pinned, min_dist, substeps, cells, keys, bucket_of, bucket_start, bucket_items, flagged,
                   dirty, screen):
    """The rule with the 26 boxes around each mass's own box too, mass by mass in index order. flagged (n,)
    and dirty (table size,) are uint8 scratch. screen=False skips the screen and evaluates every mass (the
    same result: worth it when many masses touch, as the last substep tells). Returns the number moved."""
    n = x.shape[0]
    mask = bucket_start.shape[0] - 2
    min_dist2 = min_dist * min_dist
    if screen:
        _screen(x, min_dist2, cells, keys, bucket_of, bucket_start, bucket_items, flagged)
    else:
        flagged[:] = 1
    dirty[:] = 0
    moved = 0
    for i in range(n):
        if pinned[i] or not (flagged[i] or dirty[bucket_of[i]]):
            continue
        xi, yi, zi = x[i, 0], x[i, 1], x[i, 2]
        cx, cy, cz = 0.0, 0.0, 0.0
        count = 0
        for ox in range(-1, 2):
            for oy in range(-1, 2):
                for oz in range(-1, 2):
                    bx, by, bz = cells[i, 0] + ox, cells[i, 1] + oy, cells[i, 2] + oz
                    key = _key(bx, by, bz)
                    b = _bucket(bx, by, bz, mask)
                    for e in range(bucket_start[b], bucket_start[b + 1]):
                        j = bucket_items[e]
                        if j == i or keys[j] != key:
                            continue
                        hit, px, py, pz = push(xi, yi, zi, x[j, 0], x[j, 1], x[j, 2], min_dist, min_dist2)
                        if hit:
                            cx += px
                            cy += py
                            cz += pz
                            count += 1
        if count > 0:
            x[i, 0], x[i, 1], x[i, 2] = averaged(xi, yi, zi, cx, cy, cz, count, substeps)
            moved += 1
            # every later mass that has i as a candidate must now be evaluated in full
            for ox in range(-1, 2):
                for oy in range(-1, 2):
                    for oz in range(-1, 2):
                        dirty[_bucket(cells[i, 0] + ox, cells[i, 1] + oy, cells[i, 2] + oz, mask)] = 1
    return moved


@njit(cache=True, error_model="numpy", inline="always")
def _level_pass(x, pinned, keys, bucket_items, runs, run_count, largest, lv, min_dist, substeps, chunks, screen):
    """The own-box pass in the level layout (sim.kernels.own_box), its copy and its blocks in `chunks` shares
    (largest: count_sizes's result)."""
    largest = plan_layout(runs, run_count, largest, lv)
    lx, ly, lz, lk, lp, lm, cx, cy, cz, cn = lv.lx, lv.ly, lv.lz, lv.lk, lv.lp, lv.lm, lv.cx, lv.cy, lv.cz, lv.cn
    size_count, group_offset, rank = lv.size_count, lv.group_offset, lv.rank
    for part in prange(chunks):  # runs fill disjoint entries
        copy_runs(x=x, pinned=pinned, keys=keys, bucket_items=bucket_items, runs=runs,
                  r0=run_count * part // chunks, r1=run_count * (part + 1) // chunks, size_count=size_count,
                  group_offset=group_offset, rank=rank, lx=lx, ly=ly, lz=lz, lk=lk, lp=lp, lm=lm)
    moved = 0
    for part in prange(chunks):  # buckets share no mass: the shares are independent
        moved += level_share(lx=lx, ly=ly, lz=lz, lk=lk, lp=lp, cx=cx, cy=cy, cz=cz, cn=cn, size_count=size_count,
                             group_offset=group_offset, largest=largest, part=part, parts=chunks, min_dist=min_dist,
                             substeps=substeps, screen=screen)
    for part in prange(chunks):
        write_back(x=x, lx=lx, ly=ly, lz=lz, lm=lm, group_offset=group_offset, largest=largest, part=part,
                   parts=chunks)
    return moved


@njit(cache=True, error_model="numpy", inline="always")
def self_collision_pass(x, pinned, args, chunks):
    """One pass: build the hash from x, then move each mass by the average of the corrections that would put
    it 2*thickness from every closer mass in its box (with neighbours, the 27 boxes around), divided by the
    substep count. The own-box pass runs in `chunks` shares of the buckets: inlined into a parallel function
    they run on numba's threads, with the same result. The one definition of the pass (self_collide and the
    substep loops inline it). Returns the number of masses moved."""
    h = args.tables
    cells, keys, bucket_of, bucket_start, bucket_items = h.cells, h.keys, h.bucket_of, h.bucket_start, h.bucket_items
    runs = h.runs
    min_dist, substeps = 2.0 * args.thickness, args.substeps
    n, mask, box = x.shape[0], bucket_start.shape[0] - 2, args.box  # (a parallel loop takes no tuple's field)
    if chunks > 1 and n >= THREADED_HASH_MIN_MASSES:  # below, a launch of the threads costs more than it saves
        for part in prange(chunks):  # masses share nothing here
            hash_cells(x=x, box=box, cells=cells, keys=keys, bucket_of=bucket_of, mask=mask,
                       i0=n * part // chunks, i1=n * (part + 1) // chunks)
    else:
        hash_cells(x, box, cells, keys, bucket_of, mask, 0, n)
    sort_buckets(bucket_of, bucket_start, bucket_items)
    if args.neighbours:
        moved = neighbour_pass(x, pinned, min_dist, substeps, cells, keys, bucket_of, bucket_start, bucket_items,
                               h.flagged, h.dirty, screen_worthwhile(x.shape[0], h.last_moved[0]))
    else:
        run_count = bucket_runs(bucket_of, bucket_start, bucket_items, runs)
        largest = count_sizes(runs, run_count, h.levels.size_count) if h.levels_on else 0
        if h.levels_on and levels_worthwhile(h.levels.size_count, largest):
            moved = _level_pass(x, pinned, keys, bucket_items, runs, run_count, largest, h.levels, min_dist, substeps,
                                chunks, screen_levels(x.shape[0], h.last_moved[0]))
        else:
            local, local_keys, local_hits, work = h.local, h.local_keys, h.local_hits, h.work
            run_work(runs, run_count, work)
            moved = 0
            for part in prange(chunks):  # buckets share no mass: the shares are independent
                moved += own_box_runs(x=x, pinned=pinned, min_dist=min_dist, substeps=substeps, keys=keys,
                                      bucket_items=bucket_items, runs=runs,
                                      r0=split_runs(work, run_count, part, chunks),
                                      r1=split_runs(work, run_count, part + 1, chunks), local=local,
                                      local_keys=local_keys, local_hits=local_hits)
    h.last_moved[0] = moved
    return moved


@njit(cache=True, error_model="numpy")
def self_collide(x, pinned, args):
    """self_collision_pass on one thread, for a SelfCollisionArgs whose tables fit x."""
    return self_collision_pass(x, pinned, args, 1)
