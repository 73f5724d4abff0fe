"""Replay throughput: frames/s from a 300-frame 50x50 log to an .rrd (bar: >= 1000 frames/s).

Two baselines measured in the same run say where the time goes on this machine: decoding the log alone (the
reader's ceiling) and sending already-decoded frames to rerun alone (rerun's ceiling). Peak memory of a 30-frame
and a 300-frame replay, each in its own process, shows that replay streams."""
from __future__ import annotations

import contextlib
import io
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

FRAMES = 300
BAR_FRAMES_PER_SEC = 1000.0


def _best(fn, repeats: int) -> tuple[float, float]:
    """(best wall seconds, its CPU seconds across all threads) of fn()."""
    best = (float("inf"), 0.0)
    for _ in range(repeats):
        wall, cpu = time.perf_counter(), time.process_time()
        fn()
        best = min(best, (time.perf_counter() - wall, time.process_time() - cpu))
    return best


def _quietly(fn):
    with contextlib.redirect_stdout(io.StringIO()):
        return fn()


def _peak_rss_mb(log: Path, rrd: Path, frames: int) -> float:
    # RUSAGE_CHILDREN keeps the largest child's peak, so run the smaller replay first
    subprocess.run([sys.executable, "-m", "pipeline", "replay", str(log), "--save", str(rrd), "--quiet",
                    "--frames", f"0:{frames}"], check=True, stdout=subprocess.DEVNULL)
    return resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024


def run(quick: bool) -> dict:
    import rerun as rr

    from pipeline.cli.main import main
    from pipeline.stages.rerun_entities import send_frames
    from schemas.log import open_log

    repeats = 1 if quick else 3
    with tempfile.TemporaryDirectory(prefix="clothsim-bench-replay-") as folder:
        log_path, rrd = Path(folder) / "pinned2.mcap", Path(folder) / "pinned2.rrd"
        code = main(["simulate", "pinned2", "--frames", str(FRAMES), "--out", str(log_path), "--quiet", "--force"])
        assert code == 0, "simulate failed"
        log = open_log(log_path)
        size = f"{log.topology.num_width_points}x{log.topology.num_height_points}"

        def decode_only():
            for i in range(log.frame_count):
                log.frame(i), log.stats(i)

        frames = [log.frame(i) for i in range(log.frame_count)]
        stats = [log.stats(i) for i in range(log.frame_count)]
        pinned = np.asarray(log.topology.pinned, dtype=np.intp)

        def rerun_only():
            rec = rr.RecordingStream("clothsim-bench", send_properties=False)
            rec.set_log_time_enabled(False)
            rec.set_log_tick_enabled(False)
            rec.save(Path(folder) / "rerun_only.rrd")
            for start in range(0, len(frames), 52):
                send_frames(rec, frames[start:start + 52], stats[start:start + 52],
                            log.frame_times[start:start + 52], pinned)
            rec.flush()
            rec.disconnect()

        def replay():
            assert main(["replay", str(log_path), "--save", str(rrd), "--quiet"]) == 0

        _quietly(replay)  # warm-up: rerun's first recording pays one-off set-up costs
        decode_wall, decode_cpu = _best(decode_only, repeats)
        rerun_wall, rerun_cpu = _best(rerun_only, repeats)
        replay_wall, replay_cpu = _best(lambda: _quietly(replay), repeats)
        count = log.frame_count
        result = {
            "frames": count, "cloth": size, "log_mb": round(log_path.stat().st_size / 1e6, 2),
            "rrd_mb": round(rrd.stat().st_size / 1e6, 2),
            "replay_frames_per_sec": round(count / replay_wall, 1),
            "replay_frames_per_cpu_sec": round(count / replay_cpu, 1),
            "baseline_decode_frames_per_sec": round(count / decode_wall, 1),
            "baseline_rerun_frames_per_sec": round(count / rerun_wall, 1),
            "bar_frames_per_sec": BAR_FRAMES_PER_SEC,
            "meets_bar": count / replay_wall >= BAR_FRAMES_PER_SEC,
        }
        if not quick:
            result["peak_rss_mb_30_frames"] = round(_peak_rss_mb(log_path, rrd, 30), 1)
            result["peak_rss_mb_300_frames"] = round(_peak_rss_mb(log_path, rrd, FRAMES), 1)

    print(f"replay {count} frames of {size}: {result['replay_frames_per_sec']:.0f} frames/s wall "
          f"({result['replay_frames_per_cpu_sec']:.0f} per CPU second), bar {BAR_FRAMES_PER_SEC:.0f}: "
          f"{'met' if result['meets_bar'] else 'NOT met'}")
    print(f"  baselines in this run: decode the log alone {result['baseline_decode_frames_per_sec']:.0f} frames/s, "
          f"rerun alone {result['baseline_rerun_frames_per_sec']:.0f} frames/s")
    print(f"  {result['log_mb']} MB log -> {result['rrd_mb']} MB .rrd")
    if not quick:
        print(f"  peak memory: {result['peak_rss_mb_30_frames']} MB replaying 30 frames, "
              f"{result['peak_rss_mb_300_frames']} MB replaying {FRAMES}")
    return result
