"""Compile, or load from numba's cache, every solver kernel once, in one process.

The test run calls this in pytest's controlling process before its worker processes start (conftest.py), so
the workers only load cached kernels: two processes compiling the same parallel kernel at once can leave a
mismatched cache (numba issue 10128). `python -m tests.warm` does the same by hand."""
from __future__ import annotations

import time

import numpy as np

from schemas.scene import load_scene
from sim import Simulator, build_model
from sim.corrections import Corrections
from sim.integrators import INTEGRATORS
from sim.mesh_grid import build_mesh

CASES = (("selfCollision", "true"), ("selfCollision", "neighbours"), ("sphere", "true"), ("pinned2", "false"))
# a unit cube, wound outwards: its build compiles the collider's kernels, the parallel corner_distances among them
CUBE_VERTICES = np.array([[x, y, z] for z in (0.0, 1.0) for y in (0.0, 1.0) for x in (0.0, 1.0)])
CUBE_FACES = np.array([[0, 2, 1], [1, 2, 3], [4, 5, 6], [5, 7, 6], [0, 1, 4], [1, 5, 4],
                       [2, 6, 3], [3, 6, 7], [0, 4, 2], [2, 4, 6], [1, 3, 5], [3, 7, 5]])


def warm_kernels() -> float:
    """Seconds it took: about 20 s with an empty cache, well under one with a full one."""
    started = time.perf_counter()
    for name, mode in CASES:
        scene, _ = load_scene(name, ["cloth.num_width_points=8", "cloth.num_height_points=16",
                                     "cloth.pinned=[[0, 0]]", f"simulation.self_collision={mode}"])
        model = build_model(scene)
        for integrator in INTEGRATORS:
            options = [{}] if integrator != "verlet" else [{"parallel": False}, {"parallel": True, "chunks": 2}]
            for option in options:
                simulator = Simulator(model, integrator, **option)
                for _ in simulator.frames(2):
                    pass
                simulator.substep()
        corrections = Corrections(model)  # its own entry points, which tests and the bench call directly
        corrections.self_collide(model.rest_positions.copy())
        corrections.limit_stretch(model.rest_positions.copy())
    build_mesh(CUBE_VERTICES, CUBE_FACES, 0.3)
    turned = CUBE_FACES.copy()
    turned[0] = turned[0, [0, 2, 1]]
    build_mesh(CUBE_VERTICES[turned].reshape(-1, 3), np.arange(36).reshape(-1, 3), 0.3)  # a soup, merged and turned
    return time.perf_counter() - started


if __name__ == "__main__":
    print(f"kernels ready in {warm_kernels():.1f} s")
