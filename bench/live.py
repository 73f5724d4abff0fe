"""The live view's cost at 50² (`simulate --connect`): pinned2 runs through the simulate stage's loop (run_to_log,
writing the log as the CLI does), in one process, with the live view streaming every frame (and every 4th) to a
real rerun process that saves what it receives (`rerun --port P --save`, the headless stand-in for a viewer, on
this machine as a spawned viewer would be), and without it. Whole runs alternate in shuffled pairs, as the view's
sender thread spans a run; an A/A pair of two runs without a view shows the noise floor. Each figure is the median
over the pairs of one kind's time over the bare run's beside it (> 1: slower), with the load average; and, steadier
on a busy machine, the view's own work (its copies on the solver's thread and its sender thread's CPU time) as a
share of the solving time. The rerun process's own CPU is not counted: a viewer's drawing would dwarf it."""
from __future__ import annotations

import os
import random
import socket
import statistics
import subprocess
import tempfile
import time
from pathlib import Path

from pipeline.stages.live_view import LiveView
from pipeline.stages.simulate import run_to_log
from schemas.log import LogWriter
from schemas.scene import load_scene

FRAMES = 181  # 2 s simulated, about 2 s of solving at 50² here


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def start_saving_viewer(folder: Path) -> tuple[subprocess.Popen, str]:
    port = free_port()
    import rerun_cli  # its executable itself: .venv/bin/rerun is a Python wrapper that a signal would not pass
    rerun = Path(rerun_cli.__file__).with_name("rerun")
    process = subprocess.Popen([str(rerun), "--port", str(port), "--save", str(folder / "live.rrd")],
                               stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                               env={**os.environ, "RERUN_ANALYTICS": "0"})
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline:
        with socket.socket() as s:
            if s.connect_ex(("127.0.0.1", port)) == 0:
                return process, f"rerun+http://127.0.0.1:{port}/proxy"
        time.sleep(0.2)
    process.kill()
    raise RuntimeError("the rerun process never listened")


def one_run(scene: dict, path: Path, url: str | None, every: int = 1) -> dict:
    """Seconds of solving (the loop after the kernels load, the view's on_frame copies included), process CPU
    seconds, and what the view sent."""
    view = LiveView([url], every=every, warn=lambda line: None) if url else None
    if view is not None:
        view.start(path, "bench", scene["cloth"]["num_width_points"] * scene["cloth"]["num_height_points"])
    copying = [0.0]

    def on_frame(frame):  # the view's cost on the solver's own thread: the copy onto the queue
        started = time.perf_counter()
        view.on_frame(frame)
        copying[0] += time.perf_counter() - started

    cpu = time.process_time()
    with open(path, "wb") as stream:
        started = time.perf_counter()
        result = run_to_log(scene, "bench", FRAMES, LogWriter(stream), on_frame=on_frame if view else None)
        seconds = time.perf_counter() - started - result.warm_up_s
    closing = time.perf_counter()
    if view is not None:
        view.close(path)
    return {"seconds": seconds, "cpu": time.process_time() - cpu, "close_s": time.perf_counter() - closing,
            "on_frame_s": copying[0], "sender_cpu_s": view.cpu_s if view else 0.0,
            "sent": view.sent if view else 0, "dropped": view.dropped if view else 0,
            "lost": view.lost if view else None}


def run(quick: bool = False) -> dict:
    pairs = 3 if quick else 7
    scene, _ = load_scene("pinned2", [])
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        viewer, url = start_saving_viewer(folder)
        try:
            one_run(scene, folder / "warm.mcap", url)  # kernels and rerun loaded before anything is timed
            kinds = {"view": lambda p: one_run(scene, p, url), "view_every_4": lambda p: one_run(scene, p, url, 4),
                     "control": lambda p: one_run(scene, p, None)}
            ratios, runs, rng = {k: [] for k in kinds}, {k: [] for k in kinds}, random.Random(0)
            for i in range(pairs):
                for kind, measure in kinds.items():
                    order = [kind, "bare"]
                    rng.shuffle(order)
                    got = {k: (measure if k == kind else (lambda p: one_run(scene, p, None)))(folder / f"{k}.mcap")
                           for k in order}
                    ratios[kind].append(got[kind]["seconds"] / got["bare"]["seconds"])
                    runs[kind].append({**got[kind], "bare_seconds": got["bare"]["seconds"],
                                       "bare_cpu": got["bare"]["cpu"]})
        finally:
            viewer.terminate()
            viewer.wait(30)
    results = {"frames": FRAMES, "pairs": pairs, "load_average": os.getloadavg()[0], "kinds": {}}
    for kind, values in ratios.items():
        cpu = statistics.median(r["cpu"] / r["bare_cpu"] for r in runs[kind])
        # the view's own work (the copies on the solver's thread, the sender thread's CPU) over the bare run's
        # solving time beside it: what it takes from a machine whose cores the solver uses, steadier than time
        share = statistics.median((r["on_frame_s"] + r["sender_cpu_s"]) / r["bare_seconds"] for r in runs[kind])
        copies = statistics.median(r["on_frame_s"] / r["bare_seconds"] for r in runs[kind])
        results["kinds"][kind] = {"median_time_ratio": statistics.median(values), "ratios": values,
                                  "median_cpu_ratio": cpu, "view_work_share": share, "on_frame_share": copies,
                                  "runs": runs[kind]}
        sent = runs[kind][-1]["sent"]
        print(f"pinned2 50², {FRAMES} frames, {kind}: {statistics.median(values):.3f} of the bare run's time "
              f"(median of {pairs} pairs, each {', '.join(f'{v:.2f}' for v in values)}), process CPU "
              f"{cpu:.2f}x; the view's work {100 * share:.1f} % of the solving time ({100 * copies:.2f} % on the "
              f"solver's thread); {sent} frames sent, closing {runs[kind][-1]['close_s']:.2f} s "
              f"(load {os.getloadavg()[0]:.2f})")
    return results
