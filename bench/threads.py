"""Speed that holds under load: the default solver against one thread with 0, 1 and 2 other busy processes on
pinned2 50², and the threads' gain at 50², 128² and 256².

Each figure is a ratio of two kinds of run measured beside each other, with the load average printed:
- `clothsim simulate` at its defaults and with NUMBA_NUM_THREADS=1, in fresh processes, in back-to-back pairs
  (this machine's speed drifts 10-30 % from run to run, so the median pair ratio is the figure to read);
- the same two solvers in one process (bench.turns), the adaptive one against one with no threads: steadier, as
  both see the same machine and compute the same frames.
The CLI against the solver alone is bench.log's. Real-time factors exclude the kernels' load (the CLI warms up
first, Simulator.warm_up). The busy processes are plain Python loops this module starts and stops, each bounded
to BUSY_LIMIT_S."""
from __future__ import annotations

import os
import re
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from bench.turns import side_by_side
from schemas.scene import load_scene, resize_overrides
from sim import Simulator, build_model

BUSY_LIMIT_S = 900
BUSY = f"import time\nend = time.time() + {BUSY_LIMIT_S}\nwhile time.time() < end:\n    pass\n"
FRAMES = 271  # 3 s simulated
# points -> frames a segment side by side: 0.3-1 s, so that the threads' waking after the other solver's segment
# (several ms on this machine) weighs little
SEGMENT_FRAMES = {50: 30, 128: 4, 256: 1}


def _env(threads: int | None) -> dict:
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    env.pop("NUMBA_NUM_THREADS", None)
    if threads is not None:
        env["NUMBA_NUM_THREADS"] = str(threads)
    return env


def cli_run(threads: int | None = None) -> float:
    """The real-time factor of one `clothsim simulate pinned2` (3 s simulated)."""
    with tempfile.TemporaryDirectory() as tmp:
        argv = [sys.executable, "-m", "pipeline", "simulate", "pinned2", "--frames", str(FRAMES),
                "--out", str(Path(tmp) / "run.mcap"), "--quiet"]
        out = subprocess.run(argv, capture_output=True, text=True, env=_env(threads), check=True,
                             timeout=600).stdout
    return float(re.search(r"\(([\d.]+)x real time", out).group(1))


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


def in_one_process(points: int, frames: int, rounds: int) -> float:
    """The adaptive solver's speed over one with no threads, side by side in this process."""
    scene, _ = load_scene("pinned2", resize_overrides("pinned2", points) if points != 50 else [])
    simulators = {"default": Simulator(build_model(scene)), "one": Simulator(build_model(scene), parallel=False)}
    for simulator in simulators.values():
        simulator.warm_up()
    seconds = side_by_side(simulators, frames, rounds)
    return seconds["one"] / seconds["default"]


def run(quick: bool = False) -> dict:
    pairs = 3 if quick else 9  # the CLI's runs under load: the noisiest figures, so the most of them
    rounds = 3 if quick else 8
    cli_run(threads=1)  # compile or load every kernel once before anything is timed
    results = {"load_average_at_start": os.getloadavg()[0], "under_load": {}, "threads_gain": {}}
    for busy in (0, 1, 2):
        with Busy(busy):
            runs = _in_turns({"one": lambda: cli_run(threads=1), "default": cli_run}, pairs)
            side = in_one_process(50, SEGMENT_FRAMES[50], rounds)
            load = os.getloadavg()[0]
        one, default = max(runs["one"]), max(runs["default"])
        paired = [d / o for d, o in zip(runs["default"], runs["one"])]  # each pair ran back to back
        median_pair, mean_pair = statistics.median(paired), statistics.geometric_mean(paired)
        results["under_load"][busy] = {"default_rtf": default, "one_thread_rtf": one, "ratio": default / one,
                                       "median_pair_ratio": median_pair, "geometric_mean_pair_ratio": mean_pair,
                                       "in_one_process": side, "runs": runs,
                                       "load_average": load}
        print(f"pinned2 50², {busy} busy process{'es' if busy != 1 else ''}: clothsim simulate {default:.2f}x "
              f"real time, with NUMBA_NUM_THREADS=1 {one:.2f}x (best of {pairs} each): the {pairs} back-to-back "
              f"pairs' ratios have median {median_pair:.2f} and geometric mean {mean_pair:.2f}, best against "
              f"best {default / one:.2f}; in one process, "
              f"side by side, {side:.2f} (load {load:.2f})")
    for points, frames in SEGMENT_FRAMES.items():
        gain, load = in_one_process(points, frames, rounds), os.getloadavg()[0]
        results["threads_gain"][points] = {"default_over_one_thread": gain, "load_average": load}
        print(f"pinned2 {points}²: the default solver {gain:.2f}x as fast as one thread, side by side in one "
              f"process (load {load:.2f})")
    return results
