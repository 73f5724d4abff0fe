"""The physics: a scene dict becomes a static Model and a time-varying State; integrators advance the State.

This package imports numpy and numba only. Files, logs and pictures are the pipeline's business.
"""
from sim.model import Model, build_model, prepare_meshes
from sim.modes import SelfCollision
from sim.state import State
from sim.simulator import Frame, SimulationDiverged, Simulator

__all__ = ["Model", "build_model", "prepare_meshes", "SelfCollision", "State", "Frame", "SimulationDiverged", "Simulator"]
