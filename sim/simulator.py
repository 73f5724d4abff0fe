"""Run a model frame by frame: frame 0 is the initial state, frame k the state after k*substeps substeps."""
from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Iterator

import numpy as np

from sim.corrections import CONSTRAINT_CORRECTIONS, OBJECT_CONTACTS, SELF_CONTACTS
from sim.integrators import make_integrator
from sim.kernels.diagnostics import farthest_from, kinetic_energy, max_strain
from sim.kernels.normals import vertex_normals
from sim.kernels.paths import IDENTITY_POSE, poses_at
from sim.state import State
from sim.thread_choice import PROBE_SUBSTEPS

PROBING_FRAME = 1 + 2 * PROBE_SUBSTEPS  # a first frame this long runs both loops where threads are a choice


class SimulationDiverged(RuntimeError):
    """The state stopped being finite or flew off; `frame` is the first bad frame."""

    def __init__(self, frame: int, reason: str):
        super().__init__(f"diverged at frame {frame}: {reason}")
        self.frame, self.reason = frame, reason


@dataclass
class Frame:
    index: int
    sim_time: float
    positions: np.ndarray  # (N, 3) float64, a view of the live state: copy to keep
    normals: np.ndarray  # (N, 3) float64, unit
    stats: dict = field(default_factory=dict)
    collider_poses: tuple | None = None  # (names, (C, 12) poses) where a collider moves (collider_poses)


def collider_poses(model, t: float):
    """(names, (C, 12) poses at time t) of every collider in the solver's order, planes, spheres, meshes
    ("plane[0]", ...: the log's /colliders names), the identity for the still ones; None where none moves."""
    if not model.colliders_move:
        return None
    at = poses_at(model.paths, t)
    names, poses = [], []
    for key, paths in (("plane", model.plane_paths), ("sphere", model.sphere_paths), ("mesh", model.mesh_paths)):
        for i, q in enumerate(paths):
            names.append(f"{key}[{i}]")
            poses.append(IDENTITY_POSE if q < 0 else at[q])
    return names, np.array(poses)


def scene_extent(model) -> float:
    """The scene's size about the cloth's centre: the cloth, each collider, and how far a path may take it.
    Static, so computed once per run (over a scanned mesh's vertices it costs a millisecond or more)."""
    centre = model.rest_positions.mean(0)
    extent = max(model.width, model.height)
    for s in model.spheres:
        extent = max(extent, float(np.linalg.norm(s[:3] - centre)) + s[3])
    for p in model.planes:
        extent = max(extent, float(np.linalg.norm(p[:3] - centre)))
    for mesh in model.meshes:
        extent = max(extent, float(np.linalg.norm(mesh.vertices - centre, axis=1).max()))
    if model.paths.count:  # a moving object or pin may take the cloth as far as its path goes
        extent += float(np.abs(model.paths.offsets).sum(axis=1).max(initial=0.0))
    return extent


def escape_radius(model, sim_time: float, extent: float) -> float:
    """How far from its start any mass of a healthy run can be: ten times the scene's size (scene_extent),
    plus free fall."""
    fall = 0.5 * float(np.linalg.norm(model.gravity)) * (sim_time + 1.0) ** 2
    return 10.0 * extent + 2.0 * fall


class Simulator:
    def __init__(self, model, integrator: str = "verlet", **options):
        self.model = model
        self._recipe = (integrator, options)
        self.integrator = make_integrator(integrator, model, **options)
        self.state = State.at_rest(model)
        self._scratch = State.at_rest(model)
        self._normals = np.zeros_like(self.state.positions)
        self._centre = model.rest_positions.mean(axis=0)
        self._extent = scene_extent(model)
        self.substeps_done = 0

    def warm_up(self) -> float:
        """Load every kernel this run calls, on a throwaway simulator of the same model, so that frame
        timings hold the physics only; returns the seconds it took. numba compiles the kernels once after an
        install (10-20 s) and loads them from its cache after that (0.2-0.5 s in a fresh process)."""
        started = time.perf_counter()
        name, options = self._recipe
        spare = Simulator(self.model, name, **options)
        spare.advance(PROBING_FRAME)
        try:
            spare._frame(1, 0.0)
        except SimulationDiverged:  # the kernels are loaded; the run itself finds and reports the divergence
            pass
        return time.perf_counter() - started

    def substep(self) -> None:
        self.integrator.step(self.state, self._scratch, self.model.dt)
        self.state, self._scratch = self._scratch, self.state
        self.substeps_done += 1

    def advance(self, count: int) -> None:
        """`count` substeps; in one compiled call where the integrator offers one (`advance`)."""
        run = getattr(self.integrator, "advance", None)
        if run is None:
            for _ in range(count):
                self.substep()
            return
        if run(self.state, self._scratch, self.model.dt, count):
            self.state, self._scratch = self._scratch, self.state
        self.substeps_done += count

    def _frame(self, index: int, wall: float) -> Frame:
        m, s = self.model, self.state
        sim_time = index / m.frames_per_sec
        far = farthest_from(s.positions, self._centre)
        if not np.isfinite(far):
            raise SimulationDiverged(index, "positions are no longer finite")
        if far > escape_radius(m, sim_time, self._extent):
            raise SimulationDiverged(index, f"a mass is {far:.3g} m from the cloth's start")
        vertex_normals(s.positions, m.triangles, self._normals)
        counters = self.integrator.counters
        stats = {
            "frame": index, "sim_time": sim_time, "substeps": 0 if index == 0 else m.substeps,
            "wall_time": wall, "kinetic_energy": float(kinetic_energy(s.positions, s.last_positions, m.mass, m.dt)),
            "max_strain": float(max_strain(s.positions, m.springs, m.rest_lengths)),
            "constraint_corrections": int(counters[CONSTRAINT_CORRECTIONS]),
            "object_contacts": int(counters[OBJECT_CONTACTS]),
            "self_contacts": int(counters[SELF_CONTACTS]),
        }
        counters[:] = 0
        # the poses the kernels used: the substeps' clock, not index / fps (the two differ in the last bit)
        return Frame(index, sim_time, s.positions, self._normals, stats,
                     collider_poses(m, self.substeps_done * m.dt))

    def frames(self, count: int) -> Iterator[Frame]:
        """Yield frames 0..count-1. Raises SimulationDiverged at the first bad frame, after the good ones."""
        yield self._frame(0, 0.0)
        for index in range(1, count):
            start = time.perf_counter()
            self.advance(self.model.substeps)
            yield self._frame(index, time.perf_counter() - start)
