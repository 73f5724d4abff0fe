"""XPBD: the springs as compliant distance constraints, a few Gauss-Seidel sweeps per substep.

Following the "small steps" finding (Macklin et al. 2019), the default is one sweep per substep: many
substeps of one sweep beat few substeps of many. The same colliders and corrections act afterwards.
"""
from __future__ import annotations

import numpy as np

from sim.corrections import Corrections
from sim.kernels.wind import add_wind_step, wind_args, wind_forces
from sim.kernels.xpbd import predict, project_springs


class XPBDIntegrator:
    name = "xpbd"

    def __init__(self, model, stretch_limit: bool = True, iterations: int = 1):
        if iterations < 1:
            raise ValueError(f"xpbd: iterations must be at least 1, got {iterations}")
        self.model = model
        self.iterations = int(iterations)
        self.corrections = Corrections(model, stretch_limit)
        self._springs, self._rest, ks = model.active_springs()  # a disabled kind is no constraint at all
        self._compliance = 1.0 / ks
        self._inverse_mass = np.where(model.pinned, 0.0, 1.0 / model.mass)
        self._lambdas = np.zeros(self._springs.shape[0])
        self._damping_rate = model.damping / model.dt
        self.wind = wind_args(model.wind, model.num_width_points, model.num_height_points, model.dt,
                              self.corrections.clock)

    @property
    def counters(self) -> np.ndarray:
        return self.corrections.counters

    def step(self, state_in, state_out, dt: float) -> None:
        m = self.model
        keep = 1.0 - min(self._damping_rate * dt, 1.0)
        predict(state_in.positions, state_in.last_positions, m.pinned, m.gravity, keep, dt,
                state_out.positions, state_out.last_positions)
        if self.wind.on:  # the air's force on the state the step starts from, as gravity's
            wind_forces(state_in.positions, state_in.last_positions, self.wind)
            add_wind_step(state_out.positions, m.pinned, self.wind.force, dt * dt / m.mass)
        self._lambdas[:] = 0.0
        for _ in range(self.iterations):
            project_springs(state_out.positions, self._springs, self._rest, self._compliance,
                            self._inverse_mass, dt, self._lambdas)
        self.corrections.apply(state_out)
