"""Logging overhead: pinned2's real-time factor with and without writing the log, and MB per simulated second."""
from __future__ import annotations

import tempfile
import time
from pathlib import Path

from pipeline.stages.simulate import run_to_log
from schemas.log import LogWriter
from schemas.scene import load_scene


def _run(scene, frames: int, path: Path | None) -> float:
    """The simulate stage's loop, with no log or writing one (model building included in both)."""
    start = time.perf_counter()
    if path is None:
        run_to_log(scene, "bench", frames, None)
    else:
        with open(path, "wb") as f:
            run_to_log(scene, "bench", frames, LogWriter(f))
    return time.perf_counter() - start


def run(quick: bool = False) -> dict:
    scene, _ = load_scene("pinned2")
    frames = 91 if quick else 181
    seconds = (frames - 1) / 90
    _run(scene, 3, None)  # JIT warm-up
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "bench.mcap"
        bare, logged = [], []
        for _ in range(1 if quick else 3):  # interleaved, so load changes hit both alike
            bare.append(_run(scene, frames, None))
            logged.append(_run(scene, frames, path))
        size = path.stat().st_size
    bare_s, logged_s = min(bare), min(logged)
    result = {
        "scene": "pinned2", "frames": frames,
        "rtf_without_log": seconds / bare_s, "rtf_with_log": seconds / logged_s,
        "log_overhead_fraction": logged_s / bare_s - 1.0,
        "mb_per_simulated_second": size / 1e6 / seconds,
    }
    print(f"pinned2 {frames} frames: {result['rtf_without_log']:.2f}x real time without the log, "
          f"{result['rtf_with_log']:.2f}x with it (overhead {100 * result['log_overhead_fraction']:.1f}%), "
          f"{result['mb_per_simulated_second']:.2f} MB per simulated second")
    return result
