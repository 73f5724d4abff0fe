"""Export speed and size: the reference sphere scene (50x50, 271 frames = 3 simulated seconds) exported to each
format, frames/s (best of 3, the whole stage: opening the output, reading and checking the log, writing) and MB
per simulated second. Beside it, what the reader's checks cost: reading every frame with and without them."""
from __future__ import annotations

import importlib.util
import tempfile
import time
from pathlib import Path

import numpy as np

FRAMES = 271


def _simulate(path: Path, frames: int) -> None:
    from pipeline.stages.simulate import run_to_log
    from schemas.log import LogWriter
    from schemas.scene import load_scene
    scene, _ = load_scene("sphere")
    with open(path, "wb") as f:
        run_to_log(scene, "scenes/sphere.json", frames, LogWriter(f))


def _best(fn, repeats: int) -> float:
    best = float("inf")
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - start)
    return best


def _read_all(path: Path) -> None:
    from schemas.log import open_log
    log = open_log(path)
    for i in range(log.frame_count):
        log.frame(i)


def _unchecked_frame_arrays(path, index, msg, n, fps):
    return (np.frombuffer(msg.positions, dtype="<f4").reshape(n, 3),
            np.frombuffer(msg.normals, dtype="<f4").reshape(n, 3))


def _check_overhead(path: Path, frames: int, repeats: int) -> dict:
    """Reading every frame (decompress, parse, arrays) with the checks, and with them swapped for bare
    np.frombuffer, interleaved so load changes hit both alike."""
    from schemas.log import checks
    checked, bare = [], []
    original = checks.frame_arrays
    for _ in range(repeats):
        checked.append(_best(lambda: _read_all(path), 1))
        checks.frame_arrays = _unchecked_frame_arrays
        try:
            bare.append(_best(lambda: _read_all(path), 1))
        finally:
            checks.frame_arrays = original
    return {"read_frames_per_sec_checked": frames / min(checked), "read_frames_per_sec_unchecked": frames / min(bare),
            "check_overhead_fraction": min(checked) / min(bare) - 1.0}


def run(quick: bool = False) -> dict:
    from pipeline.stages.export import FORMATS, export_log
    from schemas.log import open_log
    frames, repeats = (91, 1) if quick else (FRAMES, 3)
    seconds = (frames - 1) / 90
    result = {"scene": "sphere 50x50", "frames": frames}
    with tempfile.TemporaryDirectory() as tmp:
        log_path = Path(tmp) / "sphere.mcap"
        _simulate(log_path, frames)
        result["log_mb_per_simulated_second"] = log_path.stat().st_size / 1e6 / seconds
        log = open_log(log_path)
        for fmt in FORMATS:
            if fmt == "usd" and importlib.util.find_spec("pxr") is None:
                print("usd: skipped (usd-core is not installed)")
                continue
            out = Path(tmp) / {"usd": "out.usdc", "foxglove": "out.mcap"}.get(fmt, f"out_{fmt}")
            wall = _best(lambda: export_log(log, fmt, out, range(frames), force=True, quiet=True), repeats)
            size = sum(p.stat().st_size for p in out.iterdir()) if out.is_dir() else out.stat().st_size
            result[fmt] = {"frames_per_sec": frames / wall, "seconds": wall, "mb": size / 1e6,
                           "mb_per_simulated_second": size / 1e6 / seconds}
            print(f"{fmt:8s} {frames / wall:7.0f} frames/s ({wall:.2f} s for {frames} frames), "
                  f"{size / 1e6:6.2f} MB = {size / 1e6 / seconds:5.2f} MB per simulated second")
        if not quick:
            result["reader_checks"] = _check_overhead(log_path, frames, repeats)
            r = result["reader_checks"]
            print(f"reading every frame: {r['read_frames_per_sec_checked']:.0f} frames/s with the checks, "
                  f"{r['read_frames_per_sec_unchecked']:.0f} without (overhead "
                  f"{100 * r['check_overhead_fraction']:.1f}%)")
    print(f"log: {result['log_mb_per_simulated_second']:.2f} MB per simulated second")
    return result
