"""Cost of one substep of each integrator on pinned2 (no stretch limit, no self-collision), against verlet
measured in the same run; implicit's CG iterations; and the time to predict the critical step."""
from __future__ import annotations

import time

from schemas.scene import load_scene
from sim import Simulator, build_model
from sim.stability import critical_step

INTEGRATORS = ("verlet", "xpbd", "implicit")


def _scene(points: int, ks: float):
    scene, _ = load_scene("pinned2", [f"cloth.num_width_points={points}", f"cloth.num_height_points={points}",
                                      f"cloth.pinned=[[0,0],[{points - 1},0]]", f"cloth.ks={ks}",
                                      "simulation.self_collision=false"])
    return scene


def _substep_seconds(model, integrator: str, substeps: int, repeats: int) -> tuple[float, float]:
    simulator = Simulator(model, integrator, stretch_limit=False)
    simulator.substep()  # compile / load outside the clock
    best = float("inf")
    for _ in range(repeats):
        start = time.perf_counter()
        for _ in range(substeps):
            simulator.substep()
        best = min(best, (time.perf_counter() - start) / substeps)
    iterations = getattr(simulator.integrator, "total_iterations", 0) / max(simulator.substeps_done, 1)
    return best, iterations


def run(quick: bool) -> dict:
    sizes = (50,) if quick else (32, 50, 128)
    repeats = 2 if quick else 5
    results = {}
    for points in sizes:
        for ks in (5e3, 5e5):
            model = build_model(_scene(points, ks), 30)
            start = time.perf_counter()
            limit = critical_step(model)
            predict = time.perf_counter() - start
            row = {"critical_step_ms": limit * 1e3, "predict_seconds": predict}
            baseline = None
            for integrator in INTEGRATORS:
                seconds, iterations = _substep_seconds(model, integrator, 100 if points <= 50 else 20, repeats)
                baseline = baseline or seconds
                row[integrator] = {"substep_us": seconds * 1e6, "substeps_per_s": 1.0 / seconds,
                                   "vertex_updates_per_s": model.num_masses / seconds,
                                   "relative_to_verlet": seconds / baseline}
                if integrator == "implicit":
                    row[integrator]["cg_iterations_per_substep"] = iterations
                print(f"{points}x{points} ks={ks:g} {integrator:9s} {seconds * 1e6:9.1f} us/substep "
                      f"({seconds / baseline:4.1f}x verlet){f', {iterations:.1f} CG its' if iterations else ''}")
            print(f"{points}x{points} ks={ks:g} critical step {limit * 1e3:.3g} ms (predicted in {predict * 1e3:.0f} ms)")
            results[f"{points}x{points}_ks{ks:g}"] = row
    return results
