"""Sweep speed-up: the same 4 variants of pinned2 (50x50, ks 1 000 to 10 000) on 1 local worker and on 2,
simulated from scratch (--force) and rendered, wall time of the whole `clothsim sweep` command, worker start-up
included. The bar is 2 workers >= 1.6x faster than 1; on a shared machine the best of the repetitions counts.

Two lengths: the command's default frame 90 (1 s simulated, under half a second of work per variant) and the
write-up's pinned-cloth studies' frame 270 (sweeps/writeup-pinned-*.json, the settled cloth). Each worker's
start-up (about 0.6 s: numba, the solver, the renderer) is paid once however many workers share the variants,
so the short sweep's speed-up is bounded by it; the longer one shows what the workers themselves scale to."""
from __future__ import annotations

import subprocess
import sys
import tempfile
import time
from pathlib import Path

BAR = 1.6
VARIANTS = "cloth.ks=1000,2000,5000,10000"


def _sweep_seconds(workers: int, frame: int, out: Path) -> float:
    """Wall time of the command as a user runs it: a fresh interpreter each time, so nothing a previous sweep
    started or imported is reused."""
    argv = [sys.executable, "-m", "pipeline", "sweep", "pinned2", "--vary", VARIANTS, "--frame", str(frame),
            "--size", "160x120", "--workers", str(workers), "--out", str(out), "--force", "--quiet"]
    started = time.perf_counter()
    result = subprocess.run(argv, capture_output=True, text=True)
    seconds = time.perf_counter() - started
    if result.returncode != 0:
        raise RuntimeError(f"clothsim {' '.join(argv[3:])} exited {result.returncode}: {result.stderr.strip()}")
    return seconds


def _speedup(frame: int, repeats: int, tmp: Path) -> dict:
    times = {1: [], 2: []}
    for r in range(repeats):  # interleaved, so a burst of load from elsewhere hits both
        for workers in (1, 2):
            times[workers].append(_sweep_seconds(workers, frame, tmp / f"f{frame}-w{workers}-{r}"))
    one, two = min(times[1]), min(times[2])
    speedup = one / two
    pairs = [round(a / b, 2) for a, b in zip(times[1], times[2])]  # each repetition's own ratio shows the noise
    print(f"sweep 4 x pinned2 50x50, {frame + 1} frames: 1 worker {one:.1f} s, 2 workers {two:.1f} s "
          f"-> {speedup:.2f}x (bar {BAR}x{'' if speedup >= BAR else ', NOT met'}; per repetition {pairs})", flush=True)
    return {"variants": 4, "frames": frame + 1, "grid": "50x50", "wall_1_worker_s": round(one, 2),
            "wall_2_workers_s": round(two, 2), "all_1_worker_s": [round(t, 2) for t in times[1]],
            "all_2_workers_s": [round(t, 2) for t in times[2]], "speedup": round(speedup, 2),
            "speedup_per_repetition": pairs, "bar": BAR, "meets_bar": speedup >= BAR}


def run(quick: bool = False) -> dict:
    frames = (45,) if quick else (90, 270)
    repeats = 1 if quick else 3
    with tempfile.TemporaryDirectory(prefix="clothsim-bench-sweep-") as tmp:
        results = {f"frame_{frame}": _speedup(frame, repeats, Path(tmp)) for frame in frames}
    return results
