"""The own-box self-collision bucket by bucket, for small grids (sim.kernels.own_box lays many buckets side by
side instead, which pays from about 56x56 masses on (sim.kernels.self_collision.LEVELS_MIN_MASSES), where most
masses sit in boxes of similar counts).

own_box_runs walks bucket by bucket over a contiguous copy of the bucket's positions (index order within it, as
the reference), finds each mass's candidates closer than 2*thickness with a branch-free loop that vectorises,
and takes the reference's ordered sum only where there are any: the same result, bit for bit, as the
mass-by-mass walk. Buckets share no mass, so threads can take a share each (split_runs)."""
import numpy as np
from numba import njit

from sim.kernels.own_box import averaged, push


@njit(cache=True, error_model="numpy")
def run_work(runs, run_count, work):
    """work[r] = the pair checks of runs 0..r (sum of k * k), to split them evenly between threads."""
    total = 0
    for r in range(run_count):
        k = runs[r + 1] - runs[r]
        if k > 1:
            total += k * k
        work[r] = total


@njit(cache=True, error_model="numpy")
def split_runs(work, run_count, part, parts):
    """The first run of part `part` of `parts` with about equal work (part == parts gives run_count)."""
    if part >= parts:
        return run_count
    if part <= 0 or run_count == 0:
        return 0
    goal = work[run_count - 1] * part / parts
    lo, hi = 0, run_count  # the first run whose cumulative work reaches the goal, by bisection
    while lo < hi:
        mid = (lo + hi) // 2
        if work[mid] < goal:
            lo = mid + 1
        else:
            hi = mid
    return lo


@njit(cache=True, error_model="numpy")
def own_box_runs(x, pinned, min_dist, substeps, keys, bucket_items, runs, r0, r1, local, local_keys, local_hits):
    """The reference rule (own box only) for runs r0..r1-1 (see bucket_runs); runs of different calls share no
    mass, so calls may go in parallel. local (3, n) float64, local_keys and local_hits (n,) int64 are scratch
    for the positions, keys and a mass's candidates, in bucket order. Returns the number of masses moved.
    (A screen that finds each bucket's close pairs first, each pair once, measured slower: the loops are
    short. Keeping the candidates found by the first loop cut the dense pass of a folded cloth by 30 %.)"""
    min_dist2 = min_dist * min_dist
    lx, ly, lz, lk = local[0], local[1], local[2], local_keys
    for e in range(runs[r0], runs[r1]):  # each bucket's masses side by side
        i = bucket_items[e]
        lx[e], ly[e], lz[e] = x[i, 0], x[i, 1], x[i, 2]
        lk[e] = keys[i]
    moved = 0
    base = runs[r0]
    for r in range(r0, r1):
        start, end = runs[r], runs[r + 1]
        k = end - start
        if k < 2:  # alone in its bucket
            continue
        # views from 0: indices the compiler sees are non-negative (no wrap-around test), so loops vectorise
        bx, by, bz, bk = lx[start:end], ly[start:end], lz[start:end], lk[start:end]
        bh = local_hits[base:base + k]  # the start of this call's own range, reused: it stays in cache
        for a in range(k):
            i = bucket_items[start + a]
            if pinned[i]:
                continue
            xa, ya, za, ka = bx[a], by[a], bz[a], bk[a]
            near = 0
            for c in range(k):  # branch-free; most masses stop here
                dx = xa - bx[c]
                dy = ya - by[c]
                dz = za - bz[c]
                d2 = dx * dx + dy * dy + dz * dz
                hit = (d2 < min_dist2) & (d2 != 0.0) & (bk[c] == ka)
                bh[c] = hit
                near += hit
            if near == 0:
                continue
            cx, cy, cz = 0.0, 0.0, 0.0
            count = 0
            for c in range(k):  # the reference's sum over those candidates, in index order
                if not bh[c]:
                    continue
                hit, px, py, pz = push(xa, ya, za, bx[c], by[c], bz[c], min_dist, min_dist2)
                if hit:
                    cx += px
                    cy += py
                    cz += pz
                    count += 1
            if count > 0:
                bx[a], by[a], bz[a] = averaged(xa, ya, za, cx, cy, cz, count, substeps)
                x[i, 0], x[i, 1], x[i, 2] = bx[a], by[a], bz[a]
                moved += 1
    return moved
