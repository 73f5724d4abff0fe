"""Speed that holds under load: the default solver against one thread with 0, 1 and 2 other busy processes,
and the CLI (log written beside the solver) against the solver alone, on pinned2 at 50², 128² and 256².

Every figure is a ratio of two runs measured back to back in fresh processes, so it holds on machines of
different absolute speed; the load average is printed with it. Real-time factors exclude the kernels' load
(both the CLI and the solver-alone run warm up first, Simulator.warm_up). The busy processes are plain Python
loops this module starts and stops, each bounded to BUSY_LIMIT_S."""
from __future__ import annotations

import os
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

BUSY_LIMIT_S = 900
BUSY = f"import time\nend = time.time() + {BUSY_LIMIT_S}\nwhile time.time() < end:\n    pass\n"
SOLVER = """
import sys, time
from schemas.scene import load_scene, resize_overrides
from sim import Simulator, build_model
points, frames = int(sys.argv[1]), int(sys.argv[2])
scene, _ = load_scene("pinned2", resize_overrides("pinned2", points) if points != 50 else [])
simulator = Simulator(build_model(scene))
simulator.warm_up()
started = time.perf_counter()
for _ in simulator.frames(frames):
    pass
print("rtf", (frames - 1) / 90 / (time.perf_counter() - started))
"""
SIZES = {50: 271, 128: 46, 256: 10}  # points -> frames (3 s, 0.5 s, 0.1 s simulated)


def _env(threads: int | None) -> dict:
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    env.pop("NUMBA_NUM_THREADS", None)
    if threads is not None:
        env["NUMBA_NUM_THREADS"] = str(threads)
    return env


def solver_rtf(points: int, threads: int | None = None) -> float:
    out = subprocess.run([sys.executable, "-c", SOLVER, str(points), str(SIZES[points])], capture_output=True,
                         text=True, env=_env(threads), check=True, timeout=600).stdout
    return float(out.split("rtf")[-1])


def cli_rtf(points: int, threads: int | None = None) -> float:
    with tempfile.TemporaryDirectory() as tmp:
        argv = [sys.executable, "-m", "pipeline", "simulate", "pinned2", "--frames", str(SIZES[points]),
                "--out", str(Path(tmp) / "run.mcap"), "--quiet"]
        if points != 50:
            argv += ["--set", f"cloth.num_width_points={points}", "--set", f"cloth.num_height_points={points}",
                     "--set", f"cloth.pinned=[[0,0],[{points - 1},0]]"]
        out = subprocess.run(argv, capture_output=True, text=True, env=_env(threads), check=True,
                             timeout=600).stdout
    return float(re.search(r"\(([\d.]+)x real time", out).group(1))


def _best(measure, repeats: int) -> float:
    return max(measure() for _ in range(repeats))


class Busy:
    """`count` busy processes for the duration of a with-block (bounded: each ends by itself)."""

    def __init__(self, count: int):
        self.count, self.processes = count, []

    def __enter__(self):
        self.processes = [subprocess.Popen([sys.executable, "-c", BUSY]) for _ in range(self.count)]
        time.sleep(0.5 if self.count else 0)
        return self

    def __exit__(self, *exc):
        for p in self.processes:
            p.kill()
            p.wait()


def run(quick: bool = False) -> dict:
    repeats = 1 if quick else 2
    solver_rtf(50)  # compile or load every kernel once before anything is timed
    results = {"load_average_at_start": os.getloadavg()[0], "under_load": {}, "cli_vs_solver": {}}
    for busy in (0, 1, 2):
        with Busy(busy):
            one = _best(lambda: cli_rtf(50, threads=1), repeats)
            default = _best(lambda: cli_rtf(50), repeats)
            load = os.getloadavg()[0]
        results["under_load"][busy] = {"default_rtf": default, "one_thread_rtf": one, "ratio": default / one,
                                       "load_average": load}
        print(f"pinned2 50², {busy} busy process{'es' if busy != 1 else ''}: clothsim simulate {default:.2f}x "
              f"real time, with NUMBA_NUM_THREADS=1 {one:.2f}x: ratio {default / one:.2f} (load {load:.2f})")
    for points in SIZES:
        solver = _best(lambda: solver_rtf(points), repeats)
        solver_one = _best(lambda: solver_rtf(points, threads=1), repeats)
        cli = _best(lambda: cli_rtf(points), repeats)
        load = os.getloadavg()[0]
        results["cli_vs_solver"][points] = {"cli_rtf": cli, "solver_rtf": solver, "solver_one_thread_rtf": solver_one,
                                            "cli_over_solver": cli / solver,
                                            "threads_over_one": solver / solver_one, "load_average": load}
        print(f"pinned2 {points}²: CLI {cli:.3f}x, solver alone {solver:.3f}x (one thread {solver_one:.3f}x): "
              f"CLI/solver {cli / solver:.3f}, threads/one {solver / solver_one:.2f} (load {load:.2f})")
    return results
