"""Mesh colliders: what the mesh pass costs, how it grows, and a drape over a scanned-like mesh against a sphere.

The mesh is a "rock": a UV sphere of radius 0.3 m with radial bumps (about 8 % of the radius, several
frequencies), closed, with the thin pole triangles and uneven sizes of a scanned part, at 1k, 30k and 300k
triangles. The cloth is pinned2's material at 50 x 50 (40 x 40 for the drape), unpinned, dropped from above.

- pass share: one simulator of a draped state, its segments taken in turns (shuffled each round) with the mesh
  pass and with the same pass off (MeshArgs.count = 0); every segment starts from the same state and the same
  clearance balls. The difference is the mesh pass (and its hold after the stretch limit), as a share of the
  with-mesh substep. One simulator, not two: of two simulators built in one process the first runs 1.2-1.6x
  faster on this machine, even with the same code, which biased the older two-simulator figure. The grid's
  build time is measured apart (sim.prepare_meshes).
- drape speed: 2 s of the 40 x 40 drape over the 30k rock against the same cloth over a sphere of the rock's
  mean radius, side by side; the ratio is the sphere's seconds over the mesh's.
"""
from __future__ import annotations

import os
import time

import numpy as np

from bench.turns import in_turns, side_by_side
from schemas.scene import load_scene
from sim import Simulator, build_model, prepare_meshes

ROCK_RADIUS, CENTRE = 0.3, (0.5, 0.35, 0.5)
SIZES = {"1k": 16, "30k": 86, "300k": 274}  # UV sphere bands: about 4 x bands^2 triangles


def rock(bands: int) -> tuple[np.ndarray, np.ndarray]:
    import trimesh
    sphere = trimesh.creation.uv_sphere(radius=1.0, count=[bands, bands])
    v = np.asarray(sphere.vertices)
    bumps = 1.0 + 0.05 * np.sin(5 * v[:, 0] + 1) * np.cos(4 * v[:, 1]) + 0.03 * np.sin(11 * v[:, 2] + 7 * v[:, 0])
    return v * bumps[:, None] * ROCK_RADIUS + CENTRE, np.asarray(sphere.faces)


def cloth_scene(points: int, collider: str) -> dict:
    overrides = [f"cloth.num_width_points={points}", f"cloth.num_height_points={points}", "cloth.pinned=[]",
                 "cloth.orientation=0"]
    scene, _ = load_scene("pinned2", overrides)
    if collider == "mesh":
        scene["mesh"] = [{"file": "(bench rock)", "friction": 0.3}]
    elif collider == "sphere":
        scene["sphere"] = [{"origin": list(CENTRE), "radius": ROCK_RADIUS, "friction": 0.3}]
    return scene


def pass_share(bands: int, quick: bool) -> dict:
    vertices, triangles = rock(bands)
    scene = cloth_scene(50, "mesh")
    started = time.perf_counter()
    meshes = prepare_meshes(scene, [(vertices, triangles)])
    build_s = time.perf_counter() - started
    simulator = Simulator(build_model(scene, None, meshes))
    for _ in simulator.frames(int(0.8 * simulator.model.frames_per_sec)):  # draped over the rock
        pass
    simulator.warm_up()
    draped = simulator.state.copy()
    corrections = simulator.integrator.corrections
    with_mesh = corrections.args
    mesh = with_mesh.colliders.meshes
    # the same corrections with the mesh pass (and its hold) off: the same simulator, memory and compiled code
    without = with_mesh._replace(colliders=with_mesh.colliders._replace(meshes=mesh._replace(count=0)))
    balls = {name: getattr(mesh, name).copy() for name in ("after", "clear", "near_count", "near", "inner")}
    frames, rounds = (2, 6) if quick else (3, 20)

    def start(args):  # every segment from the same draped state and the same balls
        def again():
            corrections.args = args
            simulator.state.assign(draped)
            for key, saved in balls.items():
                getattr(mesh, key)[...] = saved
        return again

    def segment():
        simulator.advance(frames * simulator.model.substeps)

    spent = in_turns({"mesh": segment, "none": segment}, rounds,
                     prepare={"mesh": start(with_mesh), "none": start(without)})
    corrections.args = with_mesh
    substeps = frames * rounds * simulator.model.substeps
    mesh_us, none_us = (spent[k] / substeps * 1e6 for k in ("mesh", "none"))
    return {"triangles": int(len(triangles)), "build_s": build_s, "substep_us": mesh_us,
            "substep_without_us": none_us, "pass_us": mesh_us - none_us,
            "pass_share_percent": 100 * (mesh_us - none_us) / mesh_us, "cell": float(meshes[0].cell),
            "cells": int(np.prod(meshes[0].dims))}


def drape_speed(quick: bool) -> dict:
    vertices, triangles = rock(SIZES["30k"])
    simulators = {"mesh": Simulator(build_model(cloth_scene(40, "mesh"), None, [(vertices, triangles)])),
                  "sphere": Simulator(build_model(cloth_scene(40, "sphere")))}
    for simulator in simulators.values():
        simulator.warm_up()
    frames, rounds = (6, 5) if quick else (9, 20)  # 2 s at 90 frames/s
    spent = side_by_side(simulators, frames, rounds)
    return {"seconds": spent, "mesh_speed_over_sphere": spent["sphere"] / spent["mesh"]}


def run(quick: bool = False) -> dict:
    results = {"load_average_before": os.getloadavg()[0], "pass": {}}
    print(f"load average {results['load_average_before']:.2f} on {os.cpu_count()} cores (wall time, side by side)")
    print("50x50 cloth draped over a bumpy closed rock: the mesh pass per substep, against the same substep "
          "without the mesh")
    for label, bands in SIZES.items():
        if quick and label == "300k":
            continue
        r = pass_share(bands, quick)
        results["pass"][label] = r
        print(f"  {r['triangles']:7d} triangles: substep {r['substep_us']:7.1f} us, without the mesh "
              f"{r['substep_without_us']:7.1f} us: the pass {r['pass_us']:6.1f} us = {r['pass_share_percent']:4.1f} %"
              f" of the substep; grid {r['cells']} cells of {r['cell'] * 1e3:.1f} mm built in {r['build_s']:.2f} s")
    d = drape_speed(quick)
    results["drape"] = d
    print(f"40x40 drape, 2 s: over the 30k rock {d['seconds']['mesh']:.2f} s, over a sphere of its size "
          f"{d['seconds']['sphere']:.2f} s: the mesh runs at {d['mesh_speed_over_sphere']:.2f}x the sphere's speed")
    results["load_average_after"] = os.getloadavg()[0]
    print(f"load average after {results['load_average_after']:.2f}")
    return results


if __name__ == "__main__":
    run()
