"""Compile, or load from numba's cache, every solver kernel once, in one process.

The test run calls this in pytest's controlling process before its worker processes start (conftest.py), so
the workers only load cached kernels: two processes compiling the same parallel kernel at once can leave a
mismatched cache (numba issue 10128). `python -m tests.warm` does the same by hand."""
from __future__ import annotations

import time

from schemas.scene import load_scene
from sim import Simulator, build_model
from sim.corrections import Corrections
from sim.integrators import INTEGRATORS

CASES = (("selfCollision", "true"), ("selfCollision", "neighbours"), ("sphere", "true"), ("pinned2", "false"))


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
    return time.perf_counter() - started


if __name__ == "__main__":
    print(f"kernels ready in {warm_kernels():.1f} s")
