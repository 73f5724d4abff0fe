"""The time-varying State: positions and the previous substep's positions (Verlet's implicit velocity)."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(eq=False)
class State:
    positions: np.ndarray  # (N, 3) float64
    last_positions: np.ndarray  # (N, 3) float64

    @classmethod
    def at_rest(cls, model) -> "State":
        start = model.initial_positions()  # the grid, with moving pins where their paths start
        return cls(start, start.copy())

    def copy(self) -> "State":
        return State(self.positions.copy(), self.last_positions.copy())

    def assign(self, other: "State") -> None:
        self.positions[...] = other.positions
        self.last_positions[...] = other.last_positions
