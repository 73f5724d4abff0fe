"""The reference's explicit, damped Verlet integrator."""
from __future__ import annotations

import numpy as np

from sim.corrections import Corrections
from sim.kernels.springs import DIRECTIONS, direction_forces, to_planes, verlet_stencil


class VerletIntegrator:
    name = "verlet"

    def __init__(self, model, stretch_limit: bool = True):
        self.model = model
        self.corrections = Corrections(model, stretch_limit)
        nw, nh = model.num_width_points, model.num_height_points
        self._planes = np.zeros((3, nh, nw))
        self._force = np.zeros((len(DIRECTIONS), 3, nh, nw))
        self._total = np.zeros((3, nh, nw))
        self._external = model.mass * model.gravity  # gravity is the only external force

    @property
    def counters(self) -> np.ndarray:
        return self.corrections.counters

    def step(self, state_in, state_out, dt: float) -> None:
        """One substep: forces, Verlet into state_out, then self-collision, objects, stretch limit."""
        m = self.model
        to_planes(state_in.positions, m.num_width_points, m.num_height_points, self._planes)
        direction_forces(self._planes, m.direction_active, m.direction_rest, m.direction_ks, self._force)
        verlet_stencil(state_in.positions, state_in.last_positions, m.pinned, self._external, self._force,
                       m.direction_active, m.mass, 1.0 - m.damping, dt, self._total,
                       state_out.positions, state_out.last_positions)
        self.corrections.apply(state_out)
