"""The reference's explicit, damped Verlet integrator."""
from __future__ import annotations

import numba
import numpy as np

from sim.corrections import Corrections, SelfCollisionTables
from sim.kernels.springs import forces_verlet_parallel, forces_verlet_serial, padded_rest
from sim.kernels.springs import scratch as springs_scratch
from sim.kernels.substeps import verlet_substeps, verlet_substeps_parallel
from sim.modes import SelfCollision

# Below this many masses one thread wins: a parallel launch costs a microsecond or two, twice a substep, and on
# a shared machine the second core may be busy, which stalls every launch until the scheduler frees it.
PARALLEL_MIN_MASSES = 32 * 32


class VerletIntegrator:
    name = "verlet"

    def __init__(self, model, stretch_limit: bool = True, parallel: bool | None = None, chunks: int | None = None):
        """parallel: run on numba's threads (default: when there are several and the grid is big enough);
        chunks: how many blocks of rows and shares of buckets to split a substep into (default: one a thread,
        each block at least 8 rows)."""
        self.model = model
        self.corrections = Corrections(model, stretch_limit)
        nw, nh = model.num_width_points, model.num_height_points
        # (numba.get_num_threads starts numba's threads: asked only when the grid is big enough for them)
        if parallel is None:
            parallel = model.num_masses >= PARALLEL_MIN_MASSES and numba.get_num_threads() > 1
        self.parallel = bool(parallel)
        # blocks of rows for the forces (at least 8 rows each) and shares of the hash's buckets
        if chunks is None:
            chunks = max(1, min(nh // 8, numba.get_num_threads())) if self.parallel else 1
        self.chunks = int(chunks)
        self._planes, self._springs, self._forces = springs_scratch(nw, nh, self.chunks)  # margins stay 0
        self._rest = padded_rest(model.direction_rest, model.direction_ks)
        self._ks = np.ascontiguousarray(model.direction_ks, dtype=np.float64)
        self._external = model.mass * model.gravity  # gravity is the only external force
        self._kernel = forces_verlet_parallel if self.parallel else forces_verlet_serial
        self._no_hash = SelfCollisionTables(1)

    @property
    def counters(self) -> np.ndarray:
        return self.corrections.counters

    def step(self, state_in, state_out, dt: float) -> None:
        """One substep: forces, Verlet into state_out, then self-collision, objects, stretch limit."""
        m = self.model
        self._kernel(state_in.positions, state_in.last_positions, m.pinned, self._planes, self._rest, self._ks,
                     self._external, m.mass, 1.0 - m.damping, dt, self._springs, self._forces, state_out.positions,
                     state_out.last_positions)
        self.corrections.apply(state_out)

    def advance(self, state, scratch, dt: float, count: int) -> bool:
        """`count` substeps, bit-identical to `count` calls of step, in one compiled call, ping-ponging
        between state and scratch. Returns True when the result is in scratch."""
        m, c = self.model, self.corrections
        h = c.hash
        if h is None:  # typed placeholders: the kernel is skipped
            h = self._no_hash
        last_moved = np.array([h.last_moved], dtype=np.int64)
        last_corrected = np.array([c.last_corrected], dtype=np.int64)
        kernel = verlet_substeps_parallel if self.parallel else verlet_substeps
        in_scratch = kernel(
            count, self.chunks, state.positions, state.last_positions, scratch.positions, scratch.last_positions,
            (m.pinned, self._planes, self._rest, self._ks, self._external, m.mass, 1.0 - m.damping, dt,
             self._springs, self._forces),
            (c.hash is not None, m.self_collision is SelfCollision.NEIGHBOURS, m.hash_box, m.thickness,
             float(m.substeps), last_moved),
            (h.cells, h.keys, h.bucket_of, h.bucket_start, h.bucket_items, h.flagged, h.dirty, h.local,
             h.local_keys, h.local_hits, h.runs, h.work),
            (c.has_objects, m.planes, m.spheres, c._contacts),
            (c.stretch_limit, c.stretch, last_corrected),
            c.counters)
        h.last_moved = int(last_moved[0])
        c.last_corrected = int(last_corrected[0])
        return in_scratch
