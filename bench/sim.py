"""Solver speed: the core step, the self-collision hash, and each reference scene's real-time factor.

- core step: substeps/s and vertex-updates/s (masses x substeps per second) of forces + Verlet alone and of
  forces + Verlet + Provot constraint, on the pinned2 cloth at n x n (self-collision off, no colliders);
- hash: build + self-collision pass per substep on the pinned2 cloth at rest, thickness scaled with the grid
  spacing so every size has the same contact density (the per-mass work is then comparable: O(n) means the
  cost grows like the mass count), and the hash build alone;
- real time: simulated seconds per wall second of each reference scene at its own 50x50, 30 substeps per
  frame, through Simulator.frames (per-frame diagnostics included, no log), with and without self-collision,
  on as many threads as numba has (NUMBA_NUM_THREADS=1 for one), the best of 3 runs.
"""
from __future__ import annotations

import os
import time

import numpy as np

from schemas.scene import builtin_scene_names, load_scene
from sim import Simulator, build_model
from sim.corrections import Corrections
from sim.kernels.self_collision import build_hash

CORE_SIZES = (32, 50, 128, 256)
HASH_SIZES = (50, 128, 256)


def _square(n: int, self_collision) -> list[str]:
    return [f"cloth.num_width_points={n}", f"cloth.num_height_points={n}", f"cloth.pinned=[[0, 0], [{n - 1}, 0]]",
            f"simulation.self_collision={'true' if self_collision else 'false'}"]


def _timed(run, min_seconds: float, repeats: int) -> float:
    """Best of `repeats` of the seconds per call, each sample long enough to be measured."""
    run()
    calls, t = 1, 0.0
    while True:  # size a sample
        start = time.perf_counter()
        for _ in range(calls):
            run()
        t = time.perf_counter() - start
        if t >= min_seconds:
            break
        calls *= 2
    best = t / calls
    for _ in range(repeats - 1):
        start = time.perf_counter()
        for _ in range(calls):
            run()
        best = min(best, (time.perf_counter() - start) / calls)
    return best


def core_step(n: int, constraint: bool, quick: bool) -> dict:
    scene, _ = load_scene("pinned2", _square(n, False))
    model = build_model(scene)
    sim = Simulator(model, stretch_limit=constraint)
    # a frame's substeps at a time, as Simulator.frames runs them (one compiled call on small grids)
    seconds = _timed(lambda: sim.advance(model.substeps), 0.05 if quick else 0.2, 3 if quick else 5) / model.substeps
    return {"substeps_per_s": 1.0 / seconds, "vertex_updates_per_s": n * n / seconds, "us_per_substep": seconds * 1e6}


def hash_cost(n: int, quick: bool) -> dict:
    scene, _ = load_scene("pinned2", _square(n, True))
    scene["cloth"]["thickness"] *= 49.0 / (n - 1)  # the 50x50 scene's thickness-to-spacing ratio
    model = build_model(scene)
    corrections = Corrections(model)
    rng = np.random.default_rng(1)
    start = model.rest_positions + rng.uniform(-1e-3, 1e-3, model.rest_positions.shape) / n
    x = start.copy()
    h = corrections.hash

    def full():
        x[...] = start
        corrections.self_collide(x)

    def copy():
        x[...] = start

    def build():
        build_hash(start, model.hash_box, h.cells, h.keys, h.bucket_of, h.bucket_start, h.bucket_items)

    min_s, reps = (0.03, 3) if quick else (0.1, 5)
    t_copy = _timed(copy, min_s, reps)
    return {"us_per_substep": (_timed(full, min_s, reps) - t_copy) * 1e6,
            "build_us_per_substep": _timed(build, min_s, reps) * 1e6, "masses": n * n}


def real_time_factor(name: str, self_collision: bool, seconds: float, repeats: int = 3) -> float:
    """The best of `repeats` runs: a run is a fraction of a second, so one burst of load elsewhere moves it."""
    scene, _ = load_scene(name, [f"simulation.self_collision={'true' if self_collision else 'false'}"])
    model = build_model(scene)
    frames = int(round(seconds * model.frames_per_sec)) + 1
    for _ in Simulator(model).frames(2):  # compile or load the kernels outside the timing
        pass
    best = 0.0
    for _ in range(repeats):
        start = time.perf_counter()
        for _ in Simulator(model).frames(frames):
            pass
        best = max(best, (frames - 1) / model.frames_per_sec / (time.perf_counter() - start))
    return best


def run(quick: bool = False) -> dict:
    results = {"core": {}, "hash": {}, "real_time": {}, "load_average_before": os.getloadavg()[0]}
    print(f"load average {results['load_average_before']:.2f} on {os.cpu_count()} cores (the figures are wall time)")
    print("core step (pinned2 cloth, no self-collision)       substeps/s   M vertex-updates/s   us/substep")
    for n in CORE_SIZES:
        for label, constraint in (("forces+verlet", False), ("forces+verlet+constraint", True)):
            r = core_step(n, constraint, quick)
            results["core"].setdefault(f"{n}x{n}", {})[label] = r
            print(f"  {n:3d}x{n:<3d} {label:26s} {r['substeps_per_s']:18.0f} {r['vertex_updates_per_s'] / 1e6:18.1f}"
                  f" {r['us_per_substep']:12.1f}")
    print("self-collision hash per substep (build + pass; build alone)")
    for n in HASH_SIZES:
        r = hash_cost(n, quick)
        results["hash"][f"{n}x{n}"] = r
        print(f"  {n:3d}x{n:<3d} {r['us_per_substep']:10.1f} us   build {r['build_us_per_substep']:9.1f} us")
    base = results["hash"][f"{HASH_SIZES[0]}x{HASH_SIZES[0]}"]["us_per_substep"]
    top = results["hash"][f"{HASH_SIZES[-1]}x{HASH_SIZES[-1]}"]["us_per_substep"]
    results["hash"]["ratio_256_to_50"] = top / base
    print(f"  256x256 / 50x50: {top / base:.1f}x for {256 * 256 / 2500:.1f}x the masses")
    seconds = 1.0 / 3.0 if quick else 1.0
    print(f"real-time factor, 50x50 reference scenes ({seconds:.2g} s simulated)")
    for name in builtin_scene_names():
        on = real_time_factor(name, True, seconds, 1 if quick else 3)
        off = real_time_factor(name, False, seconds, 1 if quick else 3)
        results["real_time"][name] = {"self_collision": on, "no_self_collision": off}
        print(f"  {name:14s} self-collision {on:6.2f}x   without {off:6.2f}x")
    results["load_average_after"] = os.getloadavg()[0]
    return results


if __name__ == "__main__":
    run()
