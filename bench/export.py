"""Export speed and size: the reference sphere scene (50x50, 271 frames = 3 simulated seconds) exported to each
format, frames/s (best of 3, the whole stage: opening the output, reading and checking the log, writing) and MB
per simulated second. Beside it, what the reader's per-frame checks cost against the time to read a frame."""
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
    """What the per-frame checks cost: checks.frame_arrays against bare np.frombuffer over every frame's
    message (parsed once, beforehand), best of many passes, beside the time to read a frame (decompress,
    parse, check) so the share is known. Two numbers near a microsecond are compared this way because whole
    reads vary more than that from run to run on a shared machine."""
    from schemas.log import TOPIC_FRAME, checks, open_log
    from schemas.messages import WIRE
    log = open_log(path)
    n, fps = log.topology.num_vertices, log.frames_per_sec
    msgs = [WIRE["ClothFrame"].FromString(data) for ref in log._chunks
            for (topic, _), data in sorted(log._chunk_messages(ref).items()) if topic == TOPIC_FRAME]
    msgs.sort(key=lambda m: m.frame)

    def checked():
        for i, m in enumerate(msgs):
            checks.frame_arrays(path, i, m, n, fps)

    def bare():
        for i, m in enumerate(msgs):
            _unchecked_frame_arrays(path, i, m, n, fps)

    passes = 20 * repeats
    check_s = max(0.0, _best(checked, passes) - _best(bare, passes)) / len(msgs)
    read_s = _best(lambda: _read_all(path), repeats) / frames
    return {"check_us_per_frame": check_s * 1e6, "read_us_per_frame": read_s * 1e6,
            "read_frames_per_sec": 1 / read_s, "check_fraction_of_read": check_s / read_s}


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
            print(f"reading a frame: {r['read_us_per_frame']:.0f} us ({r['read_frames_per_sec']:.0f} frames/s), "
                  f"of which the checks {r['check_us_per_frame']:.1f} us ({100 * r['check_fraction_of_read']:.1f}%)")
    print(f"log: {result['log_mb_per_simulated_second']:.2f} MB per simulated second")
    return result
