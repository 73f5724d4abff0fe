"""One study run, in a worker: a scene for a simulated while on one core, its cost (this thread's CPU time)
and where the cloth ends up. Never raises on divergence: that is a result."""
from __future__ import annotations

import copy
import math
import time


def run_task(task: dict) -> dict:
    """task: scene (or scene_data, the scene loaded already), overrides, integrator, substeps, duration,
    stretch_limit, drop_objects (see plan.py)."""
    import numba
    import numpy as np
    numba.set_num_threads(1)  # this thread's solves on one core: its CPU time is then the run's cost
    from pipeline.stages.simulate import DIVERGED, run_to_log
    from schemas.scene import load_scene
    from sim.energy import total_energy

    if "scene_data" in task:
        scene = copy.deepcopy(task["scene_data"])
    else:
        scene = load_scene(task["scene"], task["overrides"])[0]
    if task.get("drop_objects"):
        scene["sphere"], scene["plane"] = [], []
    frames = int(round(task["duration"] * float(scene["simulation"]["frames_per_sec"]))) + 1
    result = {**task, "ks": float(scene["cloth"]["ks"]), "diverged": False, "diverged_frame": "", "reason": "",
              "max_strain": 0.0}
    clock = {}

    def on_frame(frame):
        if frame.index == 0:  # the clock starts at the first frame, once the kernels are loaded (run_to_log)
            clock["wall"], clock["cpu"] = time.perf_counter(), time.thread_time()
        result["max_strain"] = max(result["max_strain"], frame.stats["max_strain"])

    run = run_to_log(scene, task["scene"], frames, None, integrator=task["integrator"],
                     substeps=task.get("substeps"), on_frame=on_frame,
                     solver_options={"stretch_limit": task.get("stretch_limit", True)})
    model = run.model
    result.update(substeps=model.substeps, dt=model.dt, grid=model.num_width_points,
                  size=max(model.width, model.height),
                  weight_scale=model.mass * model.num_masses * float(np.linalg.norm(model.gravity)) * model.width)
    # the CPU time of this thread is the cost: on a shared machine, wall time measures the load
    result["cpu_per_sim_second"] = (time.thread_time() - clock["cpu"]) / task["duration"]
    result["wall_per_sim_second"] = (time.perf_counter() - clock["wall"]) / task["duration"]
    if run.status == DIVERGED:
        result.update(diverged=True, diverged_frame=run.diverged.frame, reason=run.diverged.reason, positions=None,
                      energy=math.nan, max_strain=math.nan)
    else:
        result["positions"] = run.simulator.state.positions.copy()
        result["energy"] = total_energy(run.model, run.simulator.state)
    return result
