"""Speed at scale: `pinned2` at 32² .. 512², self-collision on and off, this tree against one thread and
against the previous commit, side by side.

Each kind of run is a worker process (bench/scale_worker.py) holding one simulator: this tree at its default
threads, this tree on one thread (NUMBA_NUM_THREADS=1), and the previous commit (a `git archive` copy of
BASE_COMMIT, or --base DIR) at its defaults. All start from the same state and compute the same frames; they
run in segments of a few frames, one worker at a time, in a shuffled order each round (bench.turns' rule,
across processes), so the machine's drift hits each alike. The ratios are medians over the rounds of each
round's ratio (a burst of load from elsewhere spoils one round, not the figure). After the last round their
states are compared bit for bit: every tree must give the same trajectory.

Printed per size and self-collision setting: vertex-substeps per second (masses x substeps / s), the share
of self-collision, the Provot pass and the rest (one thread, timed on copies of the state after the run), the
peak memory of the default worker, the two ratios, the share of the default worker's substeps that its thread
choice ran on numba's threads (sim.thread_choice; "-" for a tree that does not count them), and the load
average. At 512² (at 60 substeps: see
SUBSTEPS) with self-collision the default worker then runs on to frame 30 and reports its peak memory.
"""
from __future__ import annotations

import json
import os
import random
import statistics
import subprocess
import sys
import tarfile
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
WORKER = Path(__file__).resolve().parent / "scale_worker.py"
BASE_COMMIT = "950c23e"  # main before issue 24
SIZES = (32, 50, 64, 128, 256, 512)
# points -> (frames a segment, rounds): segments of 0.1-1 s, enough rounds that the median ratio holds (with 4-6
# rounds the same tree read 0.63x and 1.65x itself at 256² in two runs minutes apart)
SEGMENTS = {32: (30, 10), 50: (20, 10), 64: (10, 10), 128: (3, 12), 256: (1, 12), 512: (1, 4)}
LONG_FRAMES = 30  # the 512² self-collision run's length for its memory figure
# pinned2's 30 substeps a frame are past the springs' critical step from about 360² on (sim.stability predicts
# 52 needed at 512²; at 30 the cloth diverges within 2 frames, in every tree): those sizes take this many
SUBSTEPS = {512: 60}


class Worker:
    def __init__(self, tree: Path, threads: int | None):
        env = {**os.environ, "PYTHONPATH": str(tree), "PYTHONUNBUFFERED": "1"}
        env.pop("NUMBA_NUM_THREADS", None)
        if threads is not None:
            env["NUMBA_NUM_THREADS"] = str(threads)
        self.process = subprocess.Popen([sys.executable, str(WORKER)], cwd=tree, env=env, stdin=subprocess.PIPE,
                                        stdout=subprocess.PIPE, text=True)

    def ask(self, **request) -> dict:
        self.process.stdin.write(json.dumps(request) + "\n")
        self.process.stdin.flush()
        line = self.process.stdout.readline()
        if not line:
            raise RuntimeError(f"a worker ended (exit {self.process.wait()}) on {request}")
        return json.loads(line)

    def close(self) -> None:
        self.process.stdin.close()
        self.process.wait(timeout=60)


def base_tree() -> Path:
    """BASE_COMMIT's files, from `git archive`, in a temporary folder kept between runs (its numba cache too)."""
    tree = Path(tempfile.gettempdir()) / f"clothsim-bench-{BASE_COMMIT}"
    if not (tree / "sim").is_dir():
        with tempfile.TemporaryDirectory() as tmp:
            archive = Path(tmp) / "base.tar"
            subprocess.run(["git", "archive", "-o", str(archive), BASE_COMMIT], cwd=ROOT, check=True)
            with tarfile.open(archive) as tar:
                tar.extractall(Path(tmp) / "base", filter="data")
            (Path(tmp) / "base").rename(tree)
    return tree


def measure(points: int, self_collision: bool, base: Path, quick: bool) -> dict:
    frames, rounds = SEGMENTS[points]
    rounds = max(2, rounds // 2) if quick else rounds
    workers = {"default": Worker(ROOT, None), "one_thread": Worker(ROOT, 1), "previous_commit": Worker(base, None)}
    try:
        setup = {"scene": "pinned2", "points": points, "self_collision": self_collision, "parallel": None,
                 "substeps": SUBSTEPS.get(points)}
        info = {name: w.ask(setup=setup) for name, w in workers.items()}
        rounds_spent, order, rng = {name: [] for name in workers}, list(workers), random.Random(points)
        threaded_share = None
        for _ in range(rounds):
            rng.shuffle(order)
            for name in order:
                answer = workers[name].ask(frames=frames)
                rounds_spent[name].append(answer["seconds"])
                if name == "default":
                    threaded_share = answer.get("threaded_share")
        spent = {name: sum(seconds) for name, seconds in rounds_spent.items()}
        digests = {name: w.ask(digest=True)["digest"] for name, w in workers.items()}
        load = os.getloadavg()[0]
        shares = workers["default"].ask(shares=True)
        memory = workers["default"].ask(memory=True)
        result = {"load_average": load}
        if points == 512 and self_collision:
            done = 1 + frames * rounds
            result["long_run"] = {"frames": LONG_FRAMES,
                                  "seconds": workers["default"].ask(frames=LONG_FRAMES - done)["seconds"],
                                  **workers["default"].ask(memory=True)}
    finally:
        for w in workers.values():
            w.close()
    masses, substeps = info["default"]["masses"], info["default"]["substeps"]
    work = masses * substeps * frames * rounds
    step, sc, provot = shares["substep_s"], shares["self_collision_s"], shares["provot_s"]
    result.update({
        "vertex_substeps_per_s": {name: work / s for name, s in spent.items()},
        "seconds_per_frame": {name: s / (frames * rounds) for name, s in spent.items()},
        "median_seconds_per_frame": {name: statistics.median(seconds) / frames
                                     for name, seconds in rounds_spent.items()},
        "over_one_thread": median_ratio(rounds_spent["one_thread"], rounds_spent["default"]),
        "over_previous_commit": median_ratio(rounds_spent["previous_commit"], rounds_spent["default"]),
        "seconds_per_round": rounds_spent,
        "default_threaded_share": threaded_share,  # of its substeps (warm-up included) on numba's threads
        "identical_to_previous_commit": len(set(digests.values())) == 1,
        "share_one_thread": {"self_collision": sc / step, "provot": provot / step,
                             "rest": max(0.0, 1.0 - (sc + provot) / step)},
        "one_thread_substep_ms": step * 1e3,
        "peak_memory_mb": memory["peak_mb"], "memory_at_start_mb": info["default"]["rss_start_mb"],
        "frames_timed": frames * rounds})
    return result


def median_ratio(slower: list, faster: list) -> float:
    """The median over rounds of slower[r] / faster[r]."""
    return statistics.median(a / b for a, b in zip(slower, faster))


def run(quick: bool = False, base: Path | None = None, sizes=SIZES) -> dict:
    label = BASE_COMMIT if base is None else base.name
    results = {"base_commit": label, "load_average_at_start": os.getloadavg()[0], "sizes": {}}
    print(f"pinned2, this tree at its defaults against one thread and against {label}, side by side "
          f"(load {results['load_average_at_start']:.2f} on {os.cpu_count()} cores; ratios: medians over rounds)")
    print(f"{'grid':>5} {'self':>4} {'M vertex-substeps/s':>20} {'1 thread':>9} {label[:8]:>8} {'x 1 thr':>8} "
          f"{'x prev':>7} {'threads':>7} {'self-coll':>9} {'provot':>7} {'rest':>6} {'peak MB':>8} {'same':>5} {'load':>5}")
    tree = base or base_tree()
    if True:
        for points in sizes:
            for self_collision in (False, True):
                r = measure(points, self_collision, tree, quick)
                results["sizes"].setdefault(str(points), {})["on" if self_collision else "off"] = r
                v, sh = r["vertex_substeps_per_s"], r["share_one_thread"]
                share = "-" if r["default_threaded_share"] is None else f"{r['default_threaded_share']:.0%}"
                print(f"{points:>4}² {'on' if self_collision else 'off':>4} {v['default'] / 1e6:20.1f} "
                      f"{v['one_thread'] / 1e6:9.1f} {v['previous_commit'] / 1e6:8.1f} {r['over_one_thread']:8.2f} "
                      f"{r['over_previous_commit']:7.2f} {share:>7} {sh['self_collision']:9.0%} {sh['provot']:7.0%} "
                      f"{sh['rest']:6.0%} {r['peak_memory_mb']:8.0f} "
                      f"{'yes' if r['identical_to_previous_commit'] else 'NO':>5} {r['load_average']:5.2f}", flush=True)
                if "long_run" in r:
                    lr = r["long_run"]
                    print(f"      512² with self-collision, {lr['frames']} frames: {lr['seconds']:.1f} s after the "
                          f"timed ones, peak memory {lr['peak_mb']:.0f} MB", flush=True)
    results["targets"] = targets(results["sizes"])
    for name, value in results["targets"].items():
        print(f"  {name}: {value:.2f}")
    return results


def targets(sizes: dict) -> dict:
    """The issue's figures from one run (the median round's seconds per frame, at the default threads)."""
    out = {}

    def spf(points, on, who="default"):
        return sizes[str(points)]["on" if on else "off"]["median_seconds_per_frame"][who]
    for points in (128, 256):
        if str(points) in sizes:
            out[f"self-collision on / off, {points}²"] = spf(points, True) / spf(points, False)
            out[f"self-collision on / off, {points}², previous commit"] = \
                spf(points, True, "previous_commit") / spf(points, False, "previous_commit")
    if "128" in sizes and "256" in sizes:
        out["256² time / 128² time, self-collision on"] = spf(256, True) / spf(128, True)
        out["the same, previous commit"] = spf(256, True, "previous_commit") / spf(128, True, "previous_commit")
    for points in (50, 128):
        if str(points) in sizes:
            out[f"default / one thread, {points}², self-collision on"] = sizes[str(points)]["on"]["over_one_thread"]
    return out


if __name__ == "__main__":
    import argparse
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--quick", action="store_true")
    parser.add_argument("--base", type=Path, help="a tree of the previous commit (default: git archive)")
    parser.add_argument("--sizes", type=int, nargs="*", default=list(SIZES))
    args = parser.parse_args()
    run(args.quick, args.base, tuple(args.sizes))
