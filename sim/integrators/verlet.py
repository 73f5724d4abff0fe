"""The reference's explicit, damped Verlet integrator."""
from __future__ import annotations

import time

import numba
import numpy as np

from sim.corrections import Corrections
from sim.kernels.springs import forces_verlet_parallel, forces_verlet_serial, padded_rest, spring_args
from sim.kernels.wind import wind_args
from sim.kernels.substeps import verlet_substeps, verlet_substeps_parallel
from sim.thread_choice import ThreadChoice

# Below this many masses one thread wins: a parallel launch costs a microsecond or two, twice a substep, and on
# a shared machine the second core may be busy, which stalls every launch until the scheduler frees it.
PARALLEL_MIN_MASSES = 32 * 32


class VerletIntegrator:
    name = "verlet"

    def __init__(self, model, stretch_limit: bool = True, parallel: bool | None = None, chunks: int | None = None):
        """parallel: True always runs on numba's threads, False never; the default, when there are several
        threads and the grid is big enough, picks frame by frame whichever is faster now (sim.thread_choice);
        chunks: how many blocks of rows and shares of buckets to split a substep into (default: one a thread,
        each block at least 8 rows)."""
        self.model = model
        self.corrections = Corrections(model, stretch_limit)
        nw, nh = model.num_width_points, model.num_height_points
        # (numba.get_num_threads starts numba's threads: asked only when the grid is big enough for them)
        adaptive = parallel is None
        if parallel is None:
            parallel = model.num_masses >= PARALLEL_MIN_MASSES and numba.get_num_threads() > 1
        self.parallel = bool(parallel)
        self.thread_choice = ThreadChoice() if adaptive and self.parallel else None
        # blocks of rows for the forces (at least 8 rows each) and shares of the hash's buckets
        if chunks is None:
            chunks = max(1, min(nh // 8, numba.get_num_threads())) if self.parallel else 1
        self.chunks = int(chunks)
        self.springs = spring_args(pinned=model.pinned, rest=padded_rest(model.direction_rest, model.direction_ks),
                                   ks=model.direction_ks, external=model.mass * model.gravity,  # gravity only
                                   mass=model.mass, keep=1.0 - model.damping, dt=model.dt,
                                   nw=nw, nh=nh, chunks=self.chunks,
                                   wind=wind_args(model.wind, model.num_width_points, model.num_height_points, model.dt,
                                                  self.corrections.clock))
        self._kernel = forces_verlet_parallel if self.parallel else forces_verlet_serial
        self._substeps = verlet_substeps_parallel if self.parallel else verlet_substeps

    @property
    def counters(self) -> np.ndarray:
        return self.corrections.counters

    def step(self, state_in, state_out, dt: float) -> None:
        """One substep: forces, Verlet into state_out, then the corrections (self-collision, objects, stretch
        limit)."""
        self.springs.dt[0] = dt
        self._kernel(state_in.positions, state_in.last_positions, self.springs, state_out.positions,
                     state_out.last_positions)
        self.corrections.apply(state_out)

    def advance(self, state, scratch, dt: float, count: int) -> bool:
        """`count` substeps, bit-identical to `count` calls of step, in one compiled call (or, when the
        thread choice probes, three), ping-ponging between state and scratch. Returns True when the result is
        in scratch."""
        self.springs.dt[0] = dt
        if self.thread_choice is None:
            return self._run(self._substeps, count, state, scratch, self.chunks)
        choice, in_scratch, remaining = self.thread_choice, False, count
        choice.start_frame()
        while remaining:
            threaded, n, _ = choice.next_segment(remaining)
            src, dst = (scratch, state) if in_scratch else (state, scratch)
            started = time.perf_counter()
            # one thread runs the grid as one block: the threads' split cost it 1.0-1.3 % (60 interleaved pairs)
            kernel, chunks = (verlet_substeps_parallel, self.chunks) if threaded else (verlet_substeps, 1)
            in_scratch ^= self._run(kernel, n, src, dst, chunks)
            choice.record(threaded, n, time.perf_counter() - started)
            remaining -= n
        choice.end_frame()
        return in_scratch

    def _run(self, kernel, count: int, state, scratch, chunks: int) -> bool:
        return kernel(count=count, chunks=chunks, x=state.positions, x_last=state.last_positions,
                      y=scratch.positions, y_last=scratch.last_positions, springs=self.springs,
                      corrections=self.corrections.args)
