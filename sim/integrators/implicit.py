"""Backward Euler, one Newton step per substep solved by Jacobi-preconditioned conjugate gradients
(Baraff & Witkin 1998). Unconditionally stable for the springs, at the price of damping that grows with dt."""
from __future__ import annotations

import numpy as np

from sim.corrections import Corrections
from sim.kernels.implicit import implicit_step
from sim.kernels.wind import wind_args, wind_forces


class ImplicitIntegrator:
    name = "implicit"

    def __init__(self, model, stretch_limit: bool = True, cg_tolerance: float = 1e-6,
                 cg_max_iterations: int = 1000):
        self.model = model
        self.cg_tolerance = float(cg_tolerance)
        self.cg_max_iterations = int(cg_max_iterations)
        self.corrections = Corrections(model, stretch_limit)
        self._springs, self._rest, self._ks = model.active_springs()
        n = model.num_masses
        self._blocks = np.zeros((self._springs.shape[0], 6))
        self._work = [np.zeros((n, 3)) for _ in range(7)]  # force, dv, r, z, p, q, preconditioner
        self._damping_rate = model.damping / model.dt
        self.wind = wind_args(model.wind, model.num_width_points, model.num_height_points, model.dt,
                              self.corrections.clock)
        self.last_iterations = 0
        self.total_iterations = 0

    @property
    def counters(self) -> np.ndarray:
        return self.corrections.counters

    def step(self, state_in, state_out, dt: float) -> None:
        m = self.model
        force, dv, r, z, p, q, precondition = self._work
        if self.wind.on:  # explicit in the step: the air's force on the state it starts from
            wind_forces(state_in.positions, state_in.last_positions, self.wind)
        self.last_iterations = implicit_step(
            state_in.positions, state_in.last_positions, m.pinned, self._springs, self._rest, self._ks, m.mass,
            m.gravity, self._damping_rate, dt, self.cg_tolerance, self.cg_max_iterations, force, self._blocks,
            dv, r, z, p, q, precondition, state_out.positions, state_out.last_positions, self.wind.on,
            self.wind.force)
        self.total_iterations += self.last_iterations
        self.corrections.apply(state_out)
