"""What happens after the integrator moves the masses, in the reference's order:
self-collision, object collisions, then the stretch limit. Shared by every integrator.

Each part runs only if the model has it: no colliders, no self-collision or no limit cost nothing.
All scratch memory is allocated here, once: a substep allocates nothing.
"""
from __future__ import annotations

import numpy as np

from sim.kernels.collisions import collide_objects
from sim.kernels.constraint import MAX_STRETCH, stretch_pass, stretch_tables
from sim.kernels.self_collision import build_hash, screen_worthwhile, self_collide, table_size
from sim.kernels.springs import DIRECTIONS
from sim.modes import SelfCollision

# Per-frame counters, summed over substeps.
CONSTRAINT_CORRECTIONS, OBJECT_CONTACTS, SELF_CONTACTS = 0, 1, 2


class SelfCollisionTables:
    """The hash's preallocated tables (see sim.kernels.self_collision)."""

    def __init__(self, n: int):
        table = table_size(n)
        self.cells = np.zeros((n, 3), dtype=np.int64)
        self.keys = np.zeros(n, dtype=np.int64)
        self.bucket_of = np.zeros(n, dtype=np.int64)
        self.bucket_start = np.zeros(table + 1, dtype=np.int64)
        self.bucket_items = np.zeros(n, dtype=np.int64)
        self.local = np.zeros((3, n))  # the own-box pass: positions, keys, candidate flags in bucket order
        self.local_keys = np.zeros(n, dtype=np.int64)
        self.local_hits = np.zeros(n, dtype=np.int64)
        self.runs = np.zeros(n + 1, dtype=np.int64)  # the non-empty buckets, and their cumulative pair work
        self.work = np.zeros(n + 1, dtype=np.int64)
        self.flagged = np.zeros(n, dtype=np.uint8)
        self.dirty = np.zeros(table, dtype=np.uint8)
        self.last_moved = 0  # masses the last substep's pass moved: whether to screen the next one


class Corrections:
    def __init__(self, model, stretch_limit: bool = True):
        self.model = model
        self.stretch_limit = stretch_limit
        n = model.num_masses
        self.counters = np.zeros(3, dtype=np.int64)
        self.has_objects = model.planes.shape[0] + model.spheres.shape[0] > 0
        self._contacts = np.zeros(n, dtype=np.uint8)
        self.hash = SelfCollisionTables(n) if model.self_collision is not SelfCollision.OFF else None
        self.stretch = stretch_tables(model.springs, model.rest_lengths, model.pinned, model.num_width_points,
                                      DIRECTIONS, MAX_STRETCH)
        self.last_corrected = 0  # springs the last substep's pass corrected

    def self_collide(self, x) -> int:
        m, h = self.model, self.hash
        build_hash(x, m.hash_box, h.cells, h.keys, h.bucket_of, h.bucket_start, h.bucket_items)
        h.last_moved = self_collide(x, m.pinned, m.thickness, float(m.substeps),
                                    m.self_collision is SelfCollision.NEIGHBOURS,
                                    h.cells, h.keys, h.bucket_of, h.bucket_start, h.bucket_items, h.flagged,
                                    h.dirty, h.local, h.local_keys, h.local_hits, h.runs, h.work,
                                    screen_worthwhile(x.shape[0], h.last_moved))
        return h.last_moved

    def limit_stretch(self, x) -> int:
        self.last_corrected = stretch_pass(x, self.model.pinned, self.stretch)
        return self.last_corrected

    def apply(self, state) -> None:
        m, x = self.model, state.positions
        if self.hash is not None:
            self.counters[SELF_CONTACTS] += self.self_collide(x)
        if self.has_objects:
            collide_objects(x, state.last_positions, m.pinned, m.planes, m.spheres, self._contacts)
            self.counters[OBJECT_CONTACTS] += int(self._contacts.sum())
        if self.stretch_limit:
            self.counters[CONSTRAINT_CORRECTIONS] += self.limit_stretch(x)
