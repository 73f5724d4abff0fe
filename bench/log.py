"""The log beside the solver, measured in one run at 50², 128² and 256²: three identical pinned2 simulators side by
side (bench.turns), one writing its frames to a log as `clothsim simulate` writes them, the others not. The third
is the control: its ratio to the first says how far two identical kinds differ here, the noise floor of the
others."""
from __future__ import annotations

import os
import tempfile
import time
from pathlib import Path

from bench.turns import side_by_side
from schemas.log import LogWriter
from schemas.scene import load_scene, resize_overrides
from sim import Simulator, build_model

SEGMENTS = {50: (17, 24), 128: (4, 8), 256: (2, 3)}  # points -> (frames a segment: one batch at 50², rounds)


def in_turns(points: int, frames: int, rounds: int, path: Path) -> dict:
    """Seconds each kind took in all, the log's own share of the solver's time, and the log's size."""
    scene, _ = load_scene("pinned2", resize_overrides("pinned2", points) if points != 50 else [])
    simulators = {kind: Simulator(build_model(scene)) for kind in ("bare", "log", "control")}
    for simulator in simulators.values():
        simulator.warm_up()
    m, spent = simulators["log"].model, {"writing": 0.0, "solving": 0.0}
    with open(path, "wb") as stream, LogWriter(stream) as writer:
        writer.write_header(scene, {}, "bench", {}, m.num_width_points, m.num_height_points, m.triangles, m.uvs,
                            m.pinned_indices)

        def write(frame):
            started = time.perf_counter()
            writer.write_frame(frame.index, frame.sim_time, frame.positions, frame.normals, frame.stats)
            spent["writing"] += time.perf_counter() - started
            spent["solving"] += frame.stats["wall_time"]

        def flush():  # the segment's own frames, charged to it
            started = time.perf_counter()
            writer.flush_frames()
            spent["writing"] += time.perf_counter() - started

        seconds = side_by_side(simulators, frames, rounds, after_frame={"log": write}, after_segment={"log": flush})
        written = writer.frames_written
    return {"seconds": seconds, "log_share_percent": 100 * spent["writing"] / spent["solving"],
            "mb_per_simulated_second": path.stat().st_size / 1e6 / (written / m.frames_per_sec)}


def run(quick: bool = False) -> dict:
    results = {}
    with tempfile.TemporaryDirectory() as tmp:
        for points, (frames, rounds) in SEGMENTS.items():
            rounds = max(1, rounds // 3) if quick else rounds
            r = in_turns(points, frames, rounds, Path(tmp) / f"{points}.mcap")
            s = r["seconds"]
            results[points] = {**r, "log_over_bare": s["bare"] / s["log"],
                               "control_over_bare": s["bare"] / s["control"], "load_average": os.getloadavg()[0]}
            print(f"pinned2 {points}², {frames}-frame segments in turns, {rounds} rounds: writing the log kept "
                  f"{s['bare'] / s['log']:.3f} of the solver's speed (control {s['bare'] / s['control']:.3f}); "
                  f"the log {r['log_share_percent']:.1f} % of the solver's time, "
                  f"{r['mb_per_simulated_second']:.2f} MB per simulated second (load {os.getloadavg()[0]:.2f})")
    return results
