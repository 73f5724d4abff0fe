"""What happens after the integrator moves the masses, in the reference's order: self-collision, object
collisions, then the stretch limit (sim.kernels.substeps.apply_corrections holds the order). Shared by every
integrator.

Each part runs only if the model has it: no colliders, no self-collision or no limit cost nothing.
The kernels' arguments and all scratch memory are built here, once: a substep allocates nothing.
"""
from __future__ import annotations

import numpy as np

from sim.kernels.collisions import Colliders
from sim.kernels.motion import motion_args
from sim.kernels.constraint import MAX_STRETCH, stretch_pass, stretch_tables
from sim.kernels.self_collision import SelfCollisionArgs, hash_tables, self_collide
from sim.kernels.springs import DIRECTIONS
from sim.mesh_grid import mesh_args
from sim.kernels.substeps import (CONSTRAINT_CORRECTIONS, OBJECT_CONTACTS, SELF_CONTACTS,  # noqa: F401 (re-exported)
                                  CorrectionArgs, correct)
from sim.modes import SelfCollision


class Corrections:
    def __init__(self, model, stretch_limit: bool = True):
        self.model = model
        self.stretch_limit = stretch_limit
        on = model.self_collision is not SelfCollision.OFF
        self.hash = hash_tables(model.num_masses) if on else None  # off: no hash memory
        self.clock = np.zeros(1, dtype=np.int64)  # substeps done: the time of moving things and of the wind
        moving = model.colliders_move  # then the colliders' placement changes: copies, the model's stay
        self.stretch = stretch_tables(model.springs, model.rest_lengths, model.pinned, model.num_width_points,
                                      DIRECTIONS, MAX_STRETCH)
        self.args = CorrectionArgs(
            pinned=model.pinned,
            self_collision=SelfCollisionArgs(
                on=on, neighbours=model.self_collision is SelfCollision.NEIGHBOURS, box=model.hash_box,
                thickness=float(model.thickness), substeps=float(model.substeps),
                tables=self.hash if on else hash_tables(1)),  # a placeholder of the same types: one compilation
            colliders=Colliders(has_objects=model.planes.shape[0] + model.spheres.shape[0] + len(model.meshes) > 0,
                                planes=model.planes.copy() if moving else model.planes,
                                spheres=model.spheres.copy() if moving else model.spheres,
                                contacts=np.zeros(model.num_masses, dtype=np.uint8),
                                meshes=mesh_args(model.meshes, model.num_masses)),
            motion=motion_args(model, self.clock),
            stretch_limit=bool(stretch_limit), stretch=self.stretch,
            last_corrected=np.zeros(1, dtype=np.int64), counters=np.zeros(3, dtype=np.int64))
        self.counters = self.args.counters

    @property
    def has_objects(self) -> bool:
        return self.args.colliders.has_objects

    @property
    def last_corrected(self) -> int:
        """Springs the last substep's stretch pass corrected."""
        return int(self.args.last_corrected[0])

    def self_collide(self, x) -> int:
        """One self-collision pass over x (nothing when the model has none). Returns the masses moved."""
        if self.hash is None:
            return 0
        return self_collide(x, self.model.pinned, self.args.self_collision)

    def limit_stretch(self, x) -> int:
        """One stretch-limit pass over x. Returns the springs corrected."""
        corrected = stretch_pass(x, self.model.pinned, self.stretch)
        self.args.last_corrected[0] = corrected
        return corrected

    def apply(self, state) -> None:
        """Every correction the model has, in order, on a state the integrator just moved."""
        correct(state.positions, state.last_positions, self.args)
