"""What wind and moving colliders cost (issue 23): 50x50 simulators side by side in one process (bench.turns),
each with a twin that lacks the feature and an A/A control (the same simulator twice) that shows the noise
floor; and the wind kernel alone against a whole substep. One thread (parallel=False): the thread choice would
add its own noise."""
from __future__ import annotations

import os
import time

import numpy as np

from bench.turns import side_by_side
from schemas.meshes import scene_meshes
from schemas.scene import load_scene
from sim import Simulator, build_model
from sim.kernels.wind import wind_forces

WIND = 'simulation.wind={"velocity": [0, 0, 8], "drag": 0.6, "gust": {"amplitude": 0.5, "period": 1.5, "seed": 7}}'
MOVE = '{"keyframes": [{"t": 0}, {"t": 10, "offset": [1.0, 0.2, 0.0], "rotation": [0, 0, -90]}]}'
TURN = '{"keyframes": [{"t": 0}, {"t": 10, "rotation": [0, 360, 0]}]}'
CASES = {  # name -> (base scene, overrides of the plain twin, overrides of the featured one)
    "wind": ("pinned2", [], [WIND]),
    "moving sphere": ("sphere", [], [f"sphere.motion={MOVE}"]),
    "moving plane": ("plane", [], [f"plane.motion={MOVE}"]),
    "moving mesh": ("table", [], [f'mesh[0].motion={TURN}']),  # issue 22's table, turning about its column
}


def _simulator(name: str, overrides: list) -> Simulator:
    scene, _ = load_scene(name, overrides)
    simulator = Simulator(build_model(scene, None, scene_meshes(scene)), "verlet", parallel=False)
    simulator.warm_up()
    return simulator


def _wind_kernel_share(rounds: int) -> dict:
    """The wind pass alone (wind_forces on a 50x50 state) against a whole substep of the windy pinned2."""
    simulator = _simulator("pinned2", [WIND])
    simulator.advance(90 * 30)  # a hanging, moving cloth, not the flat start
    wind = simulator.integrator.springs.wind
    x, x_last = simulator.state.positions, simulator.state.last_positions
    calls, substeps = 3000, 600
    kernel = substep = float("inf")
    for _ in range(rounds):
        started = time.perf_counter()
        for _ in range(calls):
            wind_forces(x, x_last, wind)
        kernel = min(kernel, (time.perf_counter() - started) / calls)
        started = time.perf_counter()
        simulator.advance(substeps)
        substep = min(substep, (time.perf_counter() - started) / substeps)
    return {"wind_pass_us": kernel * 1e6, "substep_us": substep * 1e6, "share": kernel / substep}


def run(quick: bool) -> dict:
    frames, rounds = (5, 4) if quick else (10, 9)
    results = {"load_average_before": os.getloadavg()[0]}
    print(f"50x50, one thread, {rounds} rounds of {frames} frames side by side (load {os.getloadavg()[0]:.2f})")
    for case, (name, plain, featured) in CASES.items():
        spent = side_by_side({"plain": _simulator(name, plain), "control": _simulator(name, plain),
                              "featured": _simulator(name, featured)}, frames, rounds)
        per_frame = {k: v / (frames * rounds) for k, v in spent.items()}
        ratio, control = per_frame["featured"] / per_frame["plain"], per_frame["control"] / per_frame["plain"]
        results[case] = {"ms_per_frame": {k: v * 1e3 for k, v in per_frame.items()}, "featured_over_plain": ratio,
                         "control_over_plain": control, "share_of_featured": 1.0 - 1.0 / ratio}
        print(f"  {case:14s} {per_frame['featured'] * 1e3:7.2f} against {per_frame['plain'] * 1e3:7.2f} ms a frame: "
              f"{ratio:5.3f}x (A/A control {control:5.3f}x), {100 * (1 - 1 / ratio):5.1f} % of the featured frame")
    share = _wind_kernel_share(2 if quick else 5)
    results["wind_pass"] = share
    print(f"  wind pass alone {share['wind_pass_us']:.1f} us of a {share['substep_us']:.1f} us substep: "
          f"{100 * share['share']:.1f} % (target <= 15 %)")
    results["load_average_after"] = os.getloadavg()[0]
    return results


if __name__ == "__main__":
    run(quick=False)
