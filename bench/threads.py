"""Speed that holds under load: the default solver against one thread with 0, 1 and 2 other busy processes,
and the CLI (log written inline) against the solver alone, on pinned2 at 50², 128² and 256².

Every figure is a ratio of two kinds of run in fresh processes, taken in turns (A B A B ...) and compared best
against best, so a machine whose speed drifts (this one's swings 10-20 % run to run) hurts both alike; the
load average is printed with it. The CLI also says how much of its own run went to writing the log, measured
inside that run: the steadier figure for the log's cost. Real-time factors exclude the kernels' load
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


def cli_run(points: int, threads: int | None = None) -> tuple[float, float]:
    """(real-time factor, percent of the run spent writing the log) of one `clothsim simulate`."""
    with tempfile.TemporaryDirectory() as tmp:
        argv = [sys.executable, "-m", "pipeline", "simulate", "pinned2", "--frames", str(SIZES[points]),
                "--out", str(Path(tmp) / "run.mcap"), "--quiet"]
        if points != 50:
            argv += ["--set", f"cloth.num_width_points={points}", "--set", f"cloth.num_height_points={points}",
                     "--set", f"cloth.pinned=[[0,0],[{points - 1},0]]"]
        out = subprocess.run(argv, capture_output=True, text=True, env=_env(threads), check=True,
                             timeout=600).stdout
    return (float(re.search(r"\(([\d.]+)x real time", out).group(1)),
            float(re.search(r"([\d.]+) % of it writing the log", out).group(1)))


def _in_turns(measures: dict, repeats: int) -> dict:
    """Each measure run `repeats` times, in turns: name -> its results in order."""
    results = {name: [] for name in measures}
    for _ in range(repeats):
        for name, measure in measures.items():
            results[name].append(measure())
    return results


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
    repeats = 1 if quick else 3
    pairs = 1 if quick else 5  # default and one-thread runs under load: the noisiest figures, so more of them
    solver_rtf(50)  # compile or load every kernel once before anything is timed
    results = {"load_average_at_start": os.getloadavg()[0], "under_load": {}, "cli_vs_solver": {}}
    for busy in (0, 1, 2):
        with Busy(busy):
            runs = _in_turns({"one": lambda: cli_run(50, threads=1)[0], "default": lambda: cli_run(50)[0]}, pairs)
            load = os.getloadavg()[0]
        one, default = max(runs["one"]), max(runs["default"])
        paired = sorted(d / o for d, o in zip(runs["default"], runs["one"]))  # each pair ran back to back
        median_pair = paired[len(paired) // 2]
        results["under_load"][busy] = {"default_rtf": default, "one_thread_rtf": one, "ratio": default / one,
                                       "median_pair_ratio": median_pair, "runs": runs, "load_average": load}
        print(f"pinned2 50², {busy} busy process{'es' if busy != 1 else ''}: clothsim simulate {default:.2f}x "
              f"real time, with NUMBA_NUM_THREADS=1 {one:.2f}x (best of {pairs} each): ratio {default / one:.2f}, "
              f"median of the {pairs} back-to-back pairs {median_pair:.2f} (load {load:.2f})")
    for points in SIZES:
        runs = _in_turns({"solver": lambda: solver_rtf(points), "one": lambda: solver_rtf(points, threads=1),
                          "cli": lambda: cli_run(points)}, repeats)
        solver, solver_one, load = max(runs["solver"]), max(runs["one"]), os.getloadavg()[0]
        cli, share = max(rtf for rtf, _ in runs["cli"]), min(share for _, share in runs["cli"])
        results["cli_vs_solver"][points] = {"cli_rtf": cli, "solver_rtf": solver, "solver_one_thread_rtf": solver_one,
                                            "cli_over_solver": cli / solver, "log_share_percent": share,
                                            "threads_over_one": solver / solver_one, "load_average": load}
        print(f"pinned2 {points}²: CLI {cli:.3f}x, solver alone {solver:.3f}x (one thread {solver_one:.3f}x): "
              f"CLI/solver {cli / solver:.3f}, the log {share:.1f} % of the CLI's run, "
              f"threads/one {solver / solver_one:.2f} (load {load:.2f})")
    return results
