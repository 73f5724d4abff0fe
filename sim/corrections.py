"""What happens after the integrator moves the masses, in the reference's order:
self-collision, object collisions, then the stretch limit. Shared by every integrator.

Each part runs only if the model has it: no colliders, no self-collision or no limit cost nothing.
"""
from __future__ import annotations

import numpy as np

from sim.kernels.collisions import collide_objects
from sim.kernels.constraint import MAX_STRETCH, limit_stretch
from sim.kernels.self_collision import build_hash, self_collide

# Per-frame counters, summed over substeps.
CONSTRAINT_CORRECTIONS, OBJECT_CONTACTS, SELF_CONTACTS = 0, 1, 2


class Corrections:
    def __init__(self, model, stretch_limit: bool = True):
        self.model = model
        self.stretch_limit = stretch_limit
        n = model.num_masses
        self.counters = np.zeros(3, dtype=np.int64)
        self.has_objects = model.planes.shape[0] + model.spheres.shape[0] > 0
        self._contacts = np.zeros(n, dtype=np.uint8)
        if model.self_collision != "off":
            table = 1 << max(4, int(2 * n - 1).bit_length())  # >= 2n buckets keeps them short
            self._cells = np.zeros((n, 3), dtype=np.int64)
            self._bucket_of = np.zeros(n, dtype=np.int64)
            self._bucket_start = np.zeros(table + 1, dtype=np.int64)
            self._bucket_items = np.zeros(n, dtype=np.int64)

    def apply(self, state) -> None:
        m, x = self.model, state.positions
        if m.self_collision != "off":
            build_hash(x, m.hash_box, self._cells, self._bucket_of, self._bucket_start, self._bucket_items)
            self.counters[SELF_CONTACTS] += self_collide(
                x, m.pinned, m.thickness, float(m.substeps), m.self_collision == "neighbours",
                self._cells, self._bucket_start, self._bucket_items)
        if self.has_objects:
            collide_objects(x, state.last_positions, m.pinned, m.planes, m.spheres, self._contacts)
            self.counters[OBJECT_CONTACTS] += int(self._contacts.sum())
        if self.stretch_limit:
            self.counters[CONSTRAINT_CORRECTIONS] += limit_stretch(x, m.springs, m.rest_lengths, m.pinned,
                                                                   MAX_STRETCH)
