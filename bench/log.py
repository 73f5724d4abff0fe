"""The log beside the solver, measured in one run at 50², 128² and 256²: three identical pinned2 simulators run
side by side in segments taken in turns, one writing its frames to a log (as `clothsim simulate` writes them),
the others not.

Separate runs on this machine vary by 10-30 % from one to the next, far more than the log costs. Segments of
one run, in a shuffled order each round, see the same machine, and since the simulators compute the same frames,
the cost of a frame (which drifts as the cloth folds and collides) hits all of them alike. The third simulator
is the control: its ratio to the second says how far two identical kinds differ here, the noise floor of the
others."""
from __future__ import annotations

import os
import random
import tempfile
import time
from pathlib import Path

from schemas.log import LogWriter
from schemas.scene import load_scene, resize_overrides
from sim import Simulator, build_model

SEGMENTS = {50: (17, 24), 128: (4, 8), 256: (2, 3)}  # points -> (frames a segment: one batch at 50², rounds)
KINDS = ("bare", "log", "control")


def in_turns(points: int, frames: int, rounds: int, path: Path) -> dict:
    """Seconds each kind of segment took in all, the log's own share of its segments, and the log's size."""
    scene, _ = load_scene("pinned2", resize_overrides("pinned2", points) if points != 50 else [])
    simulators = {kind: Simulator(build_model(scene)) for kind in KINDS}
    runs = {}
    for kind, simulator in simulators.items():
        simulator.warm_up()
        runs[kind] = simulator.frames(frames * rounds + 1)
    m, order, rng = simulators["log"].model, list(KINDS), random.Random(0)
    spent, writing, solving = dict.fromkeys(KINDS, 0.0), 0.0, 0.0
    with open(path, "wb") as stream, LogWriter(stream) as writer:
        writer.write_header(scene, {}, "bench", {}, m.num_width_points, m.num_height_points, m.triangles, m.uvs,
                            m.pinned_indices)
        for kind in KINDS:
            next(runs[kind])  # frame 0: the initial state
        for _ in range(rounds):
            rng.shuffle(order)
            for kind in order:
                started = time.perf_counter()
                for frame in (next(runs[kind]) for _ in range(frames)):
                    if kind == "log":
                        before = time.perf_counter()
                        writer.write_frame(frame.index, frame.sim_time, frame.positions, frame.normals, frame.stats)
                        writing += time.perf_counter() - before
                        solving += frame.stats["wall_time"]
                if kind == "log":
                    before = time.perf_counter()
                    writer.flush_frames()  # the segment's own frames, charged to it
                    writing += time.perf_counter() - before
                spent[kind] += time.perf_counter() - started
        written = writer.frames_written
    return {"seconds": spent, "log_share_percent": 100 * writing / solving,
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
