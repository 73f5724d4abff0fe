"""The reference's explicit, damped Verlet integrator."""
from __future__ import annotations

import numpy as np

from sim.corrections import Corrections
from sim.kernels.springs import spring_forces, verlet_gather


class VerletIntegrator:
    name = "verlet"

    def __init__(self, model, stretch_limit: bool = True):
        self.model = model
        self.corrections = Corrections(model, stretch_limit)
        self._spring_force = np.zeros((model.force_springs.shape[0], 3))
        self._external = model.mass * model.gravity  # gravity is the only external force

    @property
    def counters(self) -> np.ndarray:
        return self.corrections.counters

    def step(self, state_in, state_out, dt: float) -> None:
        """One substep: forces, Verlet into state_out, then self-collision, objects, stretch limit."""
        m = self.model
        spring_forces(state_in.positions, m.springs, m.force_springs, m.rest_lengths, m.spring_ks,
                      self._spring_force)
        verlet_gather(state_in.positions, state_in.last_positions, m.pinned, self._external, self._spring_force,
                      m.incident_start, m.incident_slot, m.incident_sign, m.mass, 1.0 - m.damping, dt,
                      state_out.positions, state_out.last_positions)
        self.corrections.apply(state_out)
