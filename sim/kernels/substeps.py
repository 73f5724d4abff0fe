"""A run of Verlet substeps in one compiled call: the same kernels in the same order as
VerletIntegrator.step + Corrections.apply, without a Python round trip (several microseconds of dispatch per
kernel, which at 50x50 costs as much as the physics). Bit-identical to calling step once per substep.
Serial kernels only: this is for the small grids where dispatch matters (and a cached function that calls
a parallel one can crash when it is the first parallel code a process runs)."""
import hashlib
from pathlib import Path

from numba import njit

from sim.kernels.collisions import collide_objects
from sim.kernels.constraint import stretch_pass
from sim.kernels.self_collision import build_hash, self_collide
from sim.kernels.springs import forces_verlet_serial


@njit(cache=True)
def verlet_substeps(count, x, x_last, y, y_last,
                    pinned, planes, rest, ks, external, mass, keep, dt, springs_buf, acc,
                    self_collision, neighbours, box, thickness, substeps,
                    cells, keys, bucket_of, bucket_start, bucket_items, flagged, dirty, local, local_keys, last_moved,
                    has_objects, object_planes, spheres, contacts,
                    stretch, stretch_tables, last_corrected,
                    counters):
    """`count` substeps from (x, x_last), ping-ponging with (y, y_last). counters[0..2] += constraint
    corrections, object contacts, self contacts. last_moved[0] / last_corrected[0]: what the last
    self-collision / stretch pass changed (the former decides whether the next one screens first, see
    self_collision.screen_worthwhile). Returns True when the result is in (y, y_last)."""
    in_y = False
    for _ in range(count):
        if in_y:
            src, src_last, dst, dst_last = y, y_last, x, x_last
        else:
            src, src_last, dst, dst_last = x, x_last, y, y_last
        forces_verlet_serial(src, src_last, pinned, planes, rest, ks, external, mass, keep, dt, springs_buf, acc,
                             dst, dst_last)
        if self_collision:
            build_hash(dst, box, cells, keys, bucket_of, bucket_start, bucket_items)
            last_moved[0] = self_collide(dst, pinned, thickness, substeps, neighbours, cells, keys, bucket_of,
                                         bucket_start, bucket_items, flagged, dirty, local, local_keys,
                                         32 * last_moved[0] < dst.shape[0])
            counters[2] += last_moved[0]
        if has_objects:
            collide_objects(dst, dst_last, pinned, object_planes, spheres, contacts)
            total = 0
            for i in range(contacts.shape[0]):
                total += contacts[i]
            counters[1] += total
        if stretch:
            last_corrected[0] = stretch_pass(dst, pinned, stretch_tables)
            counters[0] += last_corrected[0]
        in_y = not in_y
    return in_y


CALLEE_FILES = ("collisions.py", "constraint.py", "self_collision.py", "springs.py")


def _drop_stale_cache() -> None:
    """numba keys a cached function on its own source file only, yet the kernels it calls are compiled into
    it: after an edit to one of their files, drop this function's cache so it is rebuilt from the new code."""
    here = Path(__file__).parent
    digest = hashlib.sha256(b"".join((here / name).read_bytes() for name in CALLEE_FILES)).hexdigest()
    stamp = here / "__pycache__" / "substeps.callees"
    try:
        if stamp.read_text() == digest:
            return
    except OSError:
        pass
    verlet_substeps._cache.flush()
    try:
        stamp.parent.mkdir(exist_ok=True)
        stamp.write_text(digest)
    except OSError:  # read-only install: flushed (and recompiled) on every import, still correct
        pass


_drop_stale_cache()
