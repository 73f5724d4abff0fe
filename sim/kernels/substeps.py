"""A run of Verlet substeps in one compiled call: the same kernels in the same order as
VerletIntegrator.step + Corrections.apply, without a Python round trip (several microseconds of dispatch per
kernel, which at 50x50 costs as much as the physics). Bit-identical to calling step once per substep.

The substep loop (_run) is inlined into two entry points: verlet_substeps, on one thread, and
verlet_substeps_parallel, where its two loops over `chunks` (blocks of grid rows for the forces, shares of
the hash's buckets for the own-box self-collision) run on numba's threads. Both give the same result: every
block and share is computed exactly as on one thread. The rest (hash build, "neighbours" self-collision,
object collisions, the sequential stretch limit) runs on one thread in both. The parallel entry point is
itself the parallel function: a cached function that calls a parallel one can crash when loaded from the
cache (numba issue 8578)."""
import hashlib
from pathlib import Path

from numba import njit, prange

from sim.kernels.collisions import collide_objects
from sim.kernels.constraint import stretch_pass
from sim.kernels.self_collision import (bucket_runs, build_hash, neighbour_pass, own_box_runs, split_runs)
from sim.kernels.springs import PAD, forces_verlet_rows, to_planes_row


@njit(cache=True, error_model="numpy", inline="always")
def _run(count, chunks, x, x_last, y, y_last, springs, hashing, tables, objects, limit, counters):
    """`count` substeps from (x, x_last), ping-ponging with (y, y_last); the arguments of each stage come as a
    tuple (see VerletIntegrator.advance for their order; over 30 arguments, Python passes a call's arguments as
    *args, which numba cannot inline). springs_buf and acc hold one block per chunk. counters[0..2] += constraint corrections, object contacts,
    self contacts. last_moved[0] / last_corrected[0]: what the last self-collision / stretch pass changed (the
    former decides whether a "neighbours" pass screens first, see self_collision.screen_worthwhile). Returns
    True when the result is in (y, y_last)."""
    pinned, planes, rest, ks, external, mass, keep, dt, springs_buf, acc = springs
    self_collision, neighbours, box, thickness, substeps, last_moved = hashing
    cells, keys, bucket_of, bucket_start, bucket_items, flagged, dirty, local, local_keys, local_hits, runs, work = \
        tables
    has_objects, object_planes, spheres, contacts = objects
    stretch, stretch_tables, last_corrected = limit
    nh, nw = planes.shape[1] - 2 * PAD, planes.shape[2] - 2 * PAD
    in_y = False
    for _ in range(count):
        if in_y:
            src, src_last, dst, dst_last = y, y_last, x, x_last
        else:
            src, src_last, dst, dst_last = x, x_last, y, y_last
        for j in range(nh):
            to_planes_row(src, nw, j, planes)
        for b in prange(chunks):  # blocks of rows: each recomputes the two owner rows below it
            j0 = b * nh // chunks
            j1 = (b + 1) * nh // chunks
            if j1 > j0:
                forces_verlet_rows(src_last, pinned, planes, rest, ks, external, mass, keep, dt, j0, j1,
                                   springs_buf[b], acc[b], dst, dst_last)
        if self_collision:
            build_hash(dst, box, cells, keys, bucket_of, bucket_start, bucket_items)
            if neighbours:
                moved = neighbour_pass(dst, pinned, 2.0 * thickness, substeps, cells, keys, bucket_of,
                                       bucket_start, bucket_items, flagged, dirty, 32 * last_moved[0] < dst.shape[0])
            else:
                run_count = bucket_runs(bucket_of, bucket_start, bucket_items, runs, work)
                moved = 0
                for part in prange(chunks):
                    moved += own_box_runs(dst, pinned, 2.0 * thickness, substeps, keys, bucket_items, runs,
                                          split_runs(work, run_count, part, chunks),
                                          split_runs(work, run_count, part + 1, chunks), local, local_keys,
                                          local_hits)
            last_moved[0] = moved
            counters[2] += moved
        if has_objects:
            collide_objects(dst, dst_last, pinned, object_planes, spheres, contacts)
            touched = 0
            for i in range(contacts.shape[0]):
                touched += contacts[i]
            counters[1] += touched
        if stretch:
            last_corrected[0] = stretch_pass(dst, pinned, stretch_tables)
            counters[0] += last_corrected[0]
        in_y = not in_y
    return in_y


@njit(cache=True, error_model="numpy")
def verlet_substeps(count, chunks, x, x_last, y, y_last, springs, hashing, tables, objects, limit, counters):
    """_run on one thread (the chunks run one after another)."""
    return _run(count, chunks, x, x_last, y, y_last, springs, hashing, tables, objects, limit, counters)


@njit(cache=True, error_model="numpy", parallel=True)
def verlet_substeps_parallel(count, chunks, x, x_last, y, y_last, springs, hashing, tables, objects, limit,
                             counters):
    """_run with its chunks on numba's threads."""
    return _run(count, chunks, x, x_last, y, y_last, springs, hashing, tables, objects, limit, counters)


CALLEE_FILES = ("collisions.py", "constraint.py", "self_collision.py", "springs.py")


def _drop_stale_cache() -> None:
    """numba keys a cached function on its own source file only, yet the kernels it calls are compiled into
    it: after an edit to one of their files, drop these functions' caches so they are rebuilt from the new
    code."""
    here = Path(__file__).parent
    digest = hashlib.sha256(b"".join((here / name).read_bytes() for name in CALLEE_FILES)).hexdigest()
    stamp = here / "__pycache__" / "substeps.callees"
    try:
        if stamp.read_text() == digest:
            return
    except OSError:
        pass
    for kernel in (verlet_substeps, verlet_substeps_parallel):
        kernel._cache.flush()
    try:
        stamp.parent.mkdir(exist_ok=True)
        stamp.write_text(digest)
    except OSError:  # read-only install: flushed (and recompiled) on every import, still correct
        pass


_drop_stale_cache()
