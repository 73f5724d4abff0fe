"""The reference's own-box self-collision, laid out so that its square roots and divisions vectorise.

In the reference's rule a mass sees only the masses of its own box, in index order, and moves at once: within
a bucket (sim.kernels.self_collision's hash) the k-th mass's sum needs the moved positions of the masses
before it, so one bucket's masses go one after another. Different buckets share no mass, though. So the
buckets are grouped by their mass count k, and each group is stored level-major: entry (c, j) holds the c-th
mass (index order) of the group's j-th bucket, at offset + c * m + j for the group's m buckets. Level s of a
group then moves the s-th mass of all m buckets at once, with loops over j that are long and contiguous: for
each candidate level c in index order, every bucket's push is computed side by side (the same operations as the
reference's, so the same bits), and each bucket's sum takes the hits in c order, exactly the reference's
summation order. (Walked bucket by bucket, these loops run over k ~ 8 masses, too short to vectorise: at 128²
that walk spent three quarters of its time on the scalar square roots and divisions.)

A level whose masses have no candidate closer than 2*thickness (a flat cloth at the reference's 50², whose
grid spacing is larger than that) costs one cheap screening loop per candidate level and nothing else.
Threads take a share of every group's buckets: the shares share no mass."""
from typing import NamedTuple

import numpy as np
from numba import njit

VECTOR_MIN = 8  # narrower blocks go bucket by bucket
VECTOR_MAX_MASSES = 12  # ... and so do buckets of more masses (a folded cloth): of their many candidates few are
# close, and the bucket-by-bucket walk takes the square root and divisions only for those
BLOCK = 64  # buckets side by side: a block of 9-mass buckets (positions and keys) stays in the L1 cache


@njit(cache=True, error_model="numpy")
def push(xi, yi, zi, xj, yj, zj, min_dist, min_dist2):
    """The reference's push of mass i away from a mass j closer than 2*thickness (valid, gap * unit, ...).
    A mass at the very same spot has no direction and is skipped."""
    dx = xi - xj
    dy = yi - yj
    dz = zi - zj
    d2 = dx * dx + dy * dy + dz * dz
    if d2 >= min_dist2 or d2 == 0.0:
        return False, 0.0, 0.0, 0.0
    d = np.sqrt(d2)
    if not d < min_dist:
        return False, 0.0, 0.0, 0.0
    gap = min_dist - d
    return True, dx / d * gap, dy / d * gap, dz / d * gap


@njit(cache=True, inline="always")
def averaged(xi, yi, zi, sx, sy, sz, count, substeps):
    """Where the reference moves a mass with `count` pushes summing to s: by their average, divided by the
    substep count (the vectorised _block writes the same expression lane by lane)."""
    return xi + sx / count / substeps, yi + sy / count / substeps, zi + sz / count / substeps


class LevelTables(NamedTuple):
    """Scratch for n masses, allocated once (sim.corrections.Corrections)."""
    lx: np.ndarray  # (n,) positions, keys, pinned flags and mass indices in the level-major layout
    ly: np.ndarray
    lz: np.ndarray
    lk: np.ndarray  # (n,) int64
    lp: np.ndarray  # (n,) uint8
    lm: np.ndarray  # (n,) int64
    cx: np.ndarray  # (n,) one level's sums and hit counts, per bucket of a block (at the block's entries)
    cy: np.ndarray
    cz: np.ndarray
    cn: np.ndarray  # (n,) float64: the hit counts as floats (whole numbers, so dividing by one gives the bytes of
    # dividing by the integer), which lets the update of a level vectorise: AVX2 has no packed int64 -> float
    size_count: np.ndarray  # (n + 2,) int64: buckets of each mass count
    group_offset: np.ndarray  # (n + 2,) int64: where each count's group starts in the layout
    group_fill: np.ndarray  # (n + 2,) int64: scratch while laying out
    rank: np.ndarray  # (n + 1,) int64: each run's place among the buckets of its mass count


def level_tables(n: int) -> LevelTables:
    f, i = (lambda: np.zeros(n)), (lambda: np.zeros(n, dtype=np.int64))
    return LevelTables(lx=f(), ly=f(), lz=f(), lk=i(), lp=np.zeros(n, dtype=np.uint8), lm=i(), cx=f(), cy=f(),
                       cz=f(), cn=f(), size_count=np.zeros(n + 2, dtype=np.int64),
                       group_offset=np.zeros(n + 2, dtype=np.int64), group_fill=np.zeros(n + 2, dtype=np.int64),
                       rank=np.zeros(n + 1, dtype=np.int64))


@njit(cache=True, error_model="numpy")
def screen_levels(n, last_moved):
    """Screen each level for candidates when the last pass moved under half the masses: on a cloth finer than
    the reference's 50² nearly every mass has a neighbour within 2*thickness, and the screen only costs (the
    result is the same either way: a level the screen skips has nothing to move)."""
    return 2 * last_moved < n


@njit(cache=True, error_model="numpy")
def count_sizes(runs, run_count, size_count):
    """size_count[k] = the buckets of k masses (runs: see sim.kernels.self_collision.bucket_runs), for k up to
    the largest count, which it returns. levels_worthwhile and plan_layout read them."""
    largest = 0
    for r in range(run_count):
        largest = max(largest, runs[r + 1] - runs[r])
    size_count[:largest + 1] = 0
    for r in range(run_count):
        size_count[runs[r + 1] - runs[r]] += 1
    return largest


@njit(cache=True, error_model="numpy")
def levels_worthwhile(size_count, largest):
    """Whether most masses with company sit in buckets the vectorised blocks take (VECTOR_MAX_MASSES or fewer,
    in groups of at least BLOCK buckets), as on a flat or gently curved cloth finer than the reference's 50²:
    otherwise (a folded cloth's crowded buckets of every count) the bucket-by-bucket walk is faster."""
    vector, crowded = 0, 0
    for k in range(2, largest + 1):
        if k <= VECTOR_MAX_MASSES and size_count[k] >= BLOCK:
            vector += k * size_count[k]
        else:
            crowded += k * size_count[k]
    return vector >= 3 * crowded


@njit(cache=True, error_model="numpy")
def plan_layout(runs, run_count, largest, t):
    """Where the level-major layout puts each bucket of two or more masses, from the counts of count_sizes
    (largest: its result): the groups' offsets and each run's rank in its group. Returns the largest mass
    count (0: no bucket has two)."""
    size_count, group_offset, fill, rank = t.size_count, t.group_offset, t.group_fill, t.rank
    total = 0
    for k in range(2, largest + 1):
        group_offset[k] = total
        fill[k] = 0
        total += k * size_count[k]
    group_offset[largest + 1] = total
    for r in range(run_count):
        k = runs[r + 1] - runs[r]
        if k >= 2:
            rank[r] = fill[k]
            fill[k] += 1
    return largest if largest >= 2 else 0


@njit(cache=True, error_model="numpy")
def copy_runs(x, pinned, keys, bucket_items, runs, r0, r1, size_count, group_offset, rank, lx, ly, lz, lk, lp, lm):
    """Copy the masses of runs r0..r1-1 into the layout planned by plan_layout: runs fill disjoint entries,
    so threads can take a range each."""
    for r in range(r0, r1):
        start = runs[r]
        k = runs[r + 1] - start
        if k < 2:
            continue
        block, jj = divmod(rank[r], BLOCK)
        width = min(BLOCK, size_count[k] - block * BLOCK)
        e = group_offset[k] + block * BLOCK * k + jj
        for c in range(k):
            i = bucket_items[start + c]
            lx[e], ly[e], lz[e] = x[i, 0], x[i, 1], x[i, 2]
            lk[e], lp[e], lm[e] = keys[i], pinned[i], i
            e += width


@njit(cache=True, error_model="numpy")
def _narrow_block(bx, by, bz, bk, bp, k, w, min_dist, min_dist2, substeps):
    """_block for a block too narrow to vectorise (few buckets of this mass count) or of crowded buckets (a
    folded cloth): bucket by bucket, mass by mass, as the reference."""
    moved = 0
    for j in range(w):
        for s in range(k):
            if bp[s, j]:
                continue
            xs, ys, zs, ks = bx[s, j], by[s, j], bz[s, j], bk[s, j]
            near = 0
            for c in range(k):  # most masses stop after this screen
                dx = xs - bx[c, j]
                dy = ys - by[c, j]
                dz = zs - bz[c, j]
                d2 = dx * dx + dy * dy + dz * dz
                near += (d2 < min_dist2) & (d2 != 0.0) & (bk[c, j] == ks)
            if near == 0:
                continue
            sx, sy, sz = 0.0, 0.0, 0.0
            count = 0
            for c in range(k):
                if bk[c, j] != ks:
                    continue
                hit, px, py, pz = push(xs, ys, zs, bx[c, j], by[c, j], bz[c, j], min_dist, min_dist2)
                if hit:
                    sx += px
                    sy += py
                    sz += pz
                    count += 1
            if count > 0:
                bx[s, j], by[s, j], bz[s, j] = averaged(xs, ys, zs, sx, sy, sz, count, substeps)
                moved += 1
    return moved


@njit(cache=True, error_model="numpy")
def _block(lx, ly, lz, lk, lp, cx, cy, cz, cn, e, k, w, min_dist, min_dist2, substeps, screen):
    """The reference's pass over one block: w buckets of k masses from entry e, (k, w) level-major; screen:
    first look whether a level has any candidate at all. Returns the number of masses moved."""
    size = k * w
    bx = lx[e:e + size].reshape((k, w))
    by = ly[e:e + size].reshape((k, w))
    bz = lz[e:e + size].reshape((k, w))
    bk = lk[e:e + size].reshape((k, w))
    bp = lp[e:e + size].reshape((k, w))
    sx, sy, sz, sn = cx[e:e + w], cy[e:e + w], cz[e:e + w], cn[e:e + w]
    if w < VECTOR_MIN or k > VECTOR_MAX_MASSES:
        return _narrow_block(bx, by, bz, bk, bp, k, w, min_dist, min_dist2, substeps)
    moved = 0
    for s in range(k):  # the s-th mass of every bucket at once
        if screen:
            near = 0
            for c in range(k):  # the screen: cheap, branch-free
                if c == s:  # a mass is no candidate of its own (d2 is 0: the test below says so too)
                    continue
                for j in range(w):
                    dx = bx[s, j] - bx[c, j]
                    dy = by[s, j] - by[c, j]
                    dz = bz[s, j] - bz[c, j]
                    d2 = dx * dx + dy * dy + dz * dz
                    near += (d2 < min_dist2) & (d2 != 0.0) & (bk[c, j] == bk[s, j])
            if near == 0:
                continue
        for j in range(w):
            sx[j] = 0.0
            sy[j] = 0.0
            sz[j] = 0.0
            sn[j] = 0.0
        for c in range(k):  # candidates in index order: each bucket's sum is the reference's
            if c == s:  # its own level: every lane a miss, whose -0.0 would change no sum
                continue
            for j in range(w):  # the reference's push (push), side by side
                dx = bx[s, j] - bx[c, j]
                dy = by[s, j] - by[c, j]
                dz = bz[s, j] - bz[c, j]
                d2 = dx * dx + dy * dy + dz * dz
                d = np.sqrt(d2)
                gap = min_dist - d
                px = dx / d * gap
                py = dy / d * gap
                pz = dz / d * gap
                hit = (d2 < min_dist2) & (d2 != 0.0) & (bk[c, j] == bk[s, j]) & (d < min_dist)
                # a miss adds -0.0, which leaves every sum as it was (+ 0.0 would turn -0.0 to 0.0): a blend and a
                # store each time, where a store only on a hit compiles to masked stores, slow on AMD's cores
                sx[j] += px if hit else -0.0
                sy[j] += py if hit else -0.0
                sz[j] += pz if hit else -0.0
                sn[j] += 1.0 if hit else 0.0
        for j in range(w):  # branch-free, so that its six divisions vectorise (a branch left them scalar: about a
            count = sn[j]  # fifth of the level pass at 128²); a lane that does not move keeps its bytes
            move = (count > 0.0) & (bp[s, j] == 0)
            x0, y0, z0 = bx[s, j], by[s, j], bz[s, j]
            nx = x0 + sx[j] / count / substeps  # averaged's expression, lane by lane
            ny = y0 + sy[j] / count / substeps
            nz = z0 + sz[j] / count / substeps
            bx[s, j] = nx if move else x0
            by[s, j] = ny if move else y0
            bz[s, j] = nz if move else z0
            moved += move
    return moved


@njit(cache=True, error_model="numpy")
def level_share(lx, ly, lz, lk, lp, cx, cy, cz, cn, size_count, group_offset, largest, part, parts, min_dist,
                substeps, screen):
    """Share `part` of `parts` of every group's blocks, over LevelTables' arrays (passed one by one: a
    parallel loop cannot take a tuple this long). screen: see screen_levels. Returns the number of masses
    moved."""
    min_dist2 = min_dist * min_dist
    moved = 0
    for k in range(2, largest + 1):
        m = size_count[k]
        blocks = (m + BLOCK - 1) // BLOCK
        for b in range(blocks * part // parts, blocks * (part + 1) // parts):
            moved += _block(lx, ly, lz, lk, lp, cx, cy, cz, cn, group_offset[k] + b * BLOCK * k, k,
                            min(BLOCK, m - b * BLOCK), min_dist, min_dist2, substeps, screen)
    return moved


@njit(cache=True, error_model="numpy")
def write_back(x, lx, ly, lz, lm, group_offset, largest, part, parts):
    """The laid-out positions back into x, for share `part` of the layout's entries."""
    if largest < 2:
        return
    total = group_offset[largest + 1]
    for e in range(total * part // parts, total * (part + 1) // parts):
        i = lm[e]
        x[i, 0], x[i, 1], x[i, 2] = lx[e], ly[e], lz[e]
