"""Sweep speed-up: the same 4 variants of pinned2 (50x50, ks 1 000 to 10 000) on 1 local worker and on 2,
simulated from scratch (--force) and rendered, wall time of the whole `clothsim sweep` command in a fresh
interpreter, start-up included. Bar: 2 workers >= 1.6x faster than 1, the best of the repetitions (interleaved,
so a burst of load from elsewhere hits both).

Two lengths: the write-up's pinned-cloth studies (sweeps/writeup-pinned-*.json: frame 270, the settled cloth),
on which the bar is checked, and the command's default frame 90 (1 s simulated). A sweep pays its start-up
once, however many workers share the variants: the command's own start, and a fork server importing numba,
its compiler, the solver and the renderer, about 0.6 s in all, measured here as a one-variant sweep of one
frame. By Amdahl's law that start-up caps the speed-up even if the workers scaled perfectly; the cap is
printed beside each figure. At 90 frames, with under 0.5 s of work per variant, it is about 1.6x."""
from __future__ import annotations

import subprocess
import sys
import tempfile
import time
from pathlib import Path

BAR = 1.6
VARIANTS = "cloth.ks=1000,2000,5000,10000"
BAR_FRAME = 270  # the write-up's pinned studies
DEFAULT_FRAME = 90


def _sweep_seconds(workers: int, frame: int, out: Path, vary: str = VARIANTS, *extra: str) -> float:
    """Wall time of the command as a user runs it: a fresh interpreter each time, so nothing a previous sweep
    started or imported is reused."""
    argv = [sys.executable, "-m", "pipeline", "sweep", "pinned2", "--vary", vary, "--frame", str(frame),
            "--size", "160x120", "--workers", str(workers), "--out", str(out), "--force", "--quiet", *extra]
    started = time.perf_counter()
    result = subprocess.run(argv, capture_output=True, text=True)
    seconds = time.perf_counter() - started
    if result.returncode != 0:
        raise RuntimeError(f"clothsim {' '.join(argv[3:])} exited {result.returncode}: {result.stderr.strip()}")
    return seconds


def startup_seconds(repeats: int, tmp: Path) -> float:
    """What a sweep costs with next to no work: one variant, one frame, no tile (best of the repetitions)."""
    return min(_sweep_seconds(1, 0, tmp / f"startup-{r}", "cloth.ks=1000", "--no-render") for r in range(repeats))


def amdahl_cap(one_worker_s: float, startup_s: float, workers: int = 2) -> float:
    """The speed-up if everything but the start-up divided perfectly among the workers."""
    work = max(one_worker_s - startup_s, 0.0)
    return one_worker_s / (startup_s + work / workers)


def _speedup(frame: int, repeats: int, startup: float, tmp: Path) -> dict:
    times = {1: [], 2: []}
    for r in range(repeats):
        for workers in (1, 2):
            times[workers].append(_sweep_seconds(workers, frame, tmp / f"f{frame}-w{workers}-{r}"))
    one, two = min(times[1]), min(times[2])
    speedup = one / two
    cap = amdahl_cap(one, startup)
    work_alone = (one - startup) / max(two - startup, 1e-9)  # what the workers themselves scale to
    pairs = [round(a / b, 2) for a, b in zip(times[1], times[2])]  # each repetition's own ratio shows the noise
    checked = frame == BAR_FRAME
    verdict = (f"bar {BAR}x{'' if speedup >= BAR else ', NOT met'}" if checked else "bar checked at frame "
               f"{BAR_FRAME}")
    print(f"sweep 4 x pinned2 50x50, {frame + 1} frames: 1 worker {one:.2f} s, 2 workers {two:.2f} s "
          f"-> {speedup:.2f}x ({verdict}; Amdahl cap {cap:.2f}x; the work without the start-up {work_alone:.2f}x; "
          f"per repetition {pairs})", flush=True)
    row = {"variants": 4, "frames": frame + 1, "grid": "50x50", "wall_1_worker_s": round(one, 2),
           "wall_2_workers_s": round(two, 2), "all_1_worker_s": [round(t, 2) for t in times[1]],
           "all_2_workers_s": [round(t, 2) for t in times[2]], "speedup": round(speedup, 2),
           "speedup_per_repetition": pairs, "amdahl_cap": round(cap, 2),
           "speedup_without_startup": round(work_alone, 2)}
    if checked:
        row.update(bar=BAR, meets_bar=speedup >= BAR)
    return row


def run(quick: bool = False) -> dict:
    frames = (45,) if quick else (BAR_FRAME, DEFAULT_FRAME)
    repeats = 1 if quick else 3
    with tempfile.TemporaryDirectory(prefix="clothsim-bench-sweep-") as tmp:
        startup = startup_seconds(repeats, Path(tmp))
        print(f"sweep start-up (1 variant, 1 frame, no tile): {startup:.2f} s", flush=True)
        results = {"startup_s": round(startup, 2)}
        results.update({f"frame_{frame}": _speedup(frame, repeats, startup, Path(tmp)) for frame in frames})
    return results
