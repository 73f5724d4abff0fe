"""`simulate --connect`: a real rerun process that saves what it receives gets every frame, as a replay of the
log would send it, and the log is the one a run without a viewer writes; a missing or vanishing viewer costs one
warning line. `replay --follow`: a log still being written reaches the recording frame by frame."""
from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from pipeline.stages.rerun_entities import CLOTH, PINNED, SCENE_DOCUMENT, STAT_SERIES, WORLD
from schemas.log import LogWriter, open_log
from schemas.log.growing import GrowingLog
from schemas.scene import resize_overrides
from tests.pipeline.test_replay import Recording

REPO = Path(__file__).resolve().parents[2]
SMALL = [arg for o in resize_overrides("pinned2", 12) for arg in ("--set", o)]
ENTITIES = {WORLD, CLOTH, PINNED, SCENE_DOCUMENT, *STAT_SERIES.values()}


def clothsim(*args, **kwargs) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "pipeline", *map(str, args)], cwd=REPO, text=True,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            env={**os.environ, "PYTHONUNBUFFERED": "1"}, **kwargs)


def finished(process: subprocess.Popen, timeout: float = 300) -> tuple[int, str, str]:
    out, err = process.communicate(timeout=timeout)
    return process.returncode, out, err


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def rerun_binary() -> str:
    """rerun-sdk's own executable: `.venv/bin/rerun` is a Python wrapper whose signals do not reach it."""
    import rerun_cli
    return str(Path(rerun_cli.__file__).with_name("rerun"))


class SavingViewer:
    """`rerun --port P --save FILE`: a headless rerun that writes what it receives to an .rrd."""

    def __init__(self, path: Path):
        self.path, self.port = path, free_port()
        self.process = subprocess.Popen([rerun_binary(), "--port", str(self.port),
                                         "--save", str(path)], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                                        env={**os.environ, "RERUN_ANALYTICS": "0"})
        deadline = time.monotonic() + 120
        while socket.socket().connect_ex(("127.0.0.1", self.port)) != 0:
            assert self.process.poll() is None and time.monotonic() < deadline, "rerun never listened"
            time.sleep(0.1)

    def stop(self) -> Recording:
        self.process.send_signal(signal.SIGINT)
        self.process.wait(60)
        return Recording(self.path)

    def kill(self) -> None:
        self.process.kill()
        self.process.wait(60)


def frames_of(recording: Recording, entity=CLOTH, component="Mesh3D:vertex_positions"):
    frames, _, rows = recording.temporal(entity, component)
    return frames, rows


@pytest.mark.slow
def test_a_live_run_reaches_a_saving_viewer_whole_and_leaves_the_log_unchanged(tmp_path):
    viewer = SavingViewer(tmp_path / "live.rrd")
    try:
        code, _, err = finished(clothsim("simulate", "pinned2", *SMALL, "--frames", 40, "--out", tmp_path / "live.mcap",
                                         "--connect", viewer.port, "--quiet"))
    finally:
        recording = viewer.stop()
    assert code == 0, err
    assert "warning" not in err and "live view: 40 frames sent" in err
    code, _, err = finished(clothsim("simulate", "pinned2", *SMALL, "--frames", 40, "--out", tmp_path / "bare.mcap",
                                     "--quiet"))
    assert code == 0, err
    code, out, err = finished(clothsim("compare", tmp_path / "bare.mcap", tmp_path / "live.mcap", "--tolerance", 0))
    assert code == 0, out + err

    log = open_log(tmp_path / "live.mcap")
    assert log.finalised and log.frame_count == 40
    frames, rows = frames_of(recording)
    assert frames == list(range(40))  # every frame, once
    for i in (0, 17, 39):  # the log's own float32 values, not a re-computation
        np.testing.assert_array_equal(rows[i].reshape(-1, 3), log.frame(i).positions)
    assert recording.entities == ENTITIES
    static = recording.static(CLOTH)
    np.testing.assert_array_equal(np.asarray(static["Mesh3D:triangle_indices"].values.flatten()),
                                  log.topology.triangles.ravel())
    pinned_frames, pinned = frames_of(recording, PINNED, "Points3D:positions")
    np.testing.assert_array_equal(pinned[5].reshape(-1, 3), log.frame(5).positions[log.topology.pinned])
    energy_frames, energy = frames_of(recording, STAT_SERIES["kinetic_energy"], "Scalars:scalars")
    assert energy_frames == list(range(40))
    assert [float(e[0]) for e in energy] == [log.stats(i)["kinetic_energy"] for i in range(40)]
    document = recording.static(SCENE_DOCUMENT)["TextDocument:text"].as_py()[0]
    assert "finalised; run status: complete" in document  # sent again once the log was finished


@pytest.mark.slow
def test_view_every_k_sends_every_kth_frame(tmp_path):
    viewer = SavingViewer(tmp_path / "live.rrd")
    try:
        code, _, err = finished(clothsim("simulate", "pinned2", *SMALL, "--frames", 20, "--out", tmp_path / "l.mcap",
                                         "--connect", f"127.0.0.1:{viewer.port}", "--view-every", 3, "--quiet"))
    finally:
        recording = viewer.stop()
    assert code == 0, err
    assert frames_of(recording)[0] == list(range(0, 20, 3))
    assert open_log(tmp_path / "l.mcap").frame_count == 20


def test_no_viewer_at_the_address_is_one_warning_and_a_whole_log(tmp_path):
    port = free_port()  # nothing listens there
    code, out, err = finished(clothsim("simulate", "pinned2", *SMALL, "--frames", 15, "--out", tmp_path / "l.mcap",
                                       "--connect", port, "--quiet"))
    assert code == 0, err
    assert err.count("\n") == 1 and "warning: live view lost" in err and str(port) in err
    log = open_log(tmp_path / "l.mcap")
    assert log.finalised and log.frame_count == 15 and log.run["status"] == "complete"


@pytest.mark.slow
def test_a_viewer_that_closes_mid_run_is_one_warning_and_the_run_goes_on(tmp_path):
    viewer = SavingViewer(tmp_path / "live.rrd")
    run = clothsim("simulate", "pinned2", *SMALL, "--frames", 3000, "--out", tmp_path / "l.mcap",
                   "--connect", viewer.port, "--quiet")
    deadline = time.monotonic() + 120
    while not (viewer.path.exists() and viewer.path.stat().st_size > 100_000):  # frames are arriving
        assert run.poll() is None and time.monotonic() < deadline
        time.sleep(0.02)
    viewer.kill()
    code, _, err = finished(run)
    assert code == 0, err
    warnings = [line for line in err.splitlines() if "warning" in line]
    assert len(warnings) == 1 and "live view lost" in warnings[0], err
    log = open_log(tmp_path / "l.mcap")
    assert log.finalised and log.frame_count == 3000


def test_a_growing_log_is_read_frame_by_frame_until_it_is_finalised(tmp_path, pinned_grid):
    from pipeline.stages.simulate import run_to_log

    source = tmp_path / "source.mcap"
    with open(source, "wb") as stream:
        run_to_log(pinned_grid(6, 5000), "test", 12, LogWriter(stream))
    done = open_log(source)
    path = tmp_path / "growing.mcap"
    stream = open(path, "wb")
    writer = LogWriter(stream, batch_bytes=0, chunk_size=1)  # each frame reaches the file as its own chunk
    growing = GrowingLog(path)
    assert growing.poll() == 0 and growing.log is None  # the file is there, its header is not
    topo = done.topology
    writer.write_header(done.scene, done.solver, done.source, done.versions, topo.num_width_points,
                        topo.num_height_points, topo.triangles, topo.uvs, topo.pinned)
    assert growing.poll() == 0 and growing.log.topology.num_vertices == 36
    seen = 0
    for frame, stats in zip(done.frames(), done.iter_stats()):
        writer.write_frame(frame.frame, frame.sim_time, frame.positions, frame.normals, stats)
        stream.flush()
        seen += growing.poll()
        assert seen == frame.frame + 1 and not growing.finished
        np.testing.assert_array_equal(growing.log.frame(frame.frame).positions, frame.positions)
    writer.close()
    stream.close()
    growing.poll()
    assert growing.finished and growing.log.finalised and growing.log.frame_count == 12
    assert growing.log.run["status"] == "complete"


@pytest.mark.slow
def test_replay_follow_streams_a_log_another_process_writes(tmp_path):
    log_path = tmp_path / "run.mcap"
    run = clothsim("simulate", "pinned2", *SMALL, "--frames", 400, "--out", log_path, "--quiet")
    deadline = time.monotonic() + 120
    while not log_path.exists():
        assert run.poll() is None and time.monotonic() < deadline
        time.sleep(0.01)
    follow = clothsim("replay", log_path, "--follow", "--save", tmp_path / "follow.rrd", "--quiet")
    code, _, err = finished(run)
    assert code == 0, err
    code, out, err = finished(follow)
    assert code == 0, err
    assert "400 frames replayed" in out
    recording, log = Recording(tmp_path / "follow.rrd"), open_log(log_path)
    frames, rows = frames_of(recording)
    assert frames == list(range(400))
    np.testing.assert_array_equal(rows[399].reshape(-1, 3), log.frame(399).positions)
    assert recording.entities == ENTITIES
    assert "finalised; run status: complete" in recording.static(SCENE_DOCUMENT)["TextDocument:text"].as_py()[0]


def test_replay_follow_of_a_log_that_stops_growing_gives_up_with_a_warning(tmp_path):
    path = tmp_path / "killed.mcap"
    source = open_log(REPO / "tests" / "golden" / "pinned2.mcap")
    with open(path, "wb") as stream:  # a writer killed after frame 4: no summary, never finalised
        writer = LogWriter(stream, batch_bytes=0, chunk_size=1)
        topo = source.topology
        writer.write_header(source.scene, source.solver, source.source, source.versions, topo.num_width_points,
                            topo.num_height_points, topo.triangles, topo.uvs, topo.pinned)
        for frame, stats in zip(source.frames(0, 5), source.iter_stats(0, 5)):
            writer.write_frame(frame.frame, frame.sim_time, frame.positions, frame.normals, stats)
        writer.flush_frames()
    code, out, err = finished(clothsim("replay", path, "--follow", "--follow-timeout", 1, "--save",
                                       tmp_path / "k.rrd", "--quiet"))
    assert code == 1 and "5 frames replayed" in out
    assert "not finalised" in err and "after 5 frames" in err
    assert frames_of(Recording(tmp_path / "k.rrd"))[0] == list(range(5))


@pytest.mark.slow
def test_replay_follow_of_a_side_log_goes_on_after_it_is_renamed_over_its_target(tmp_path, run_cli):
    target = tmp_path / "run.mcap"
    assert run_cli("simulate", "pinned2", *SMALL, "--frames", "3", "--out", str(target)).returncode == 0
    run = clothsim("simulate", "pinned2", *SMALL, "--frames", 3000, "--out", target, "--force", "--quiet")
    deadline = time.monotonic() + 120
    while not list(tmp_path.glob(".run.*.part.mcap")):
        assert run.poll() is None and time.monotonic() < deadline
        time.sleep(0.01)
    side, = tmp_path.glob(".run.*.part.mcap")
    follow = clothsim("replay", side, "--follow", "--save", tmp_path / "follow.rrd", "--quiet")
    code, _, err = finished(run)
    assert code == 0 and str(side) in err  # the run said which name it writes
    code, out, err = finished(follow)
    assert code == 0, err
    assert "3000 frames replayed" in out and not side.exists()
    assert sorted(frames_of(Recording(tmp_path / "follow.rrd"))[0]) == list(range(3000))  # each once (rerun may
    # write its chunks of a long stream out of frame order)


class BlackHole:
    """A TCP port that accepts connections and never reads or answers: the slowest viewer there is."""

    def __init__(self):
        self.server = socket.create_server(("127.0.0.1", 0))
        self.port, self.clients = self.server.getsockname()[1], []
        import threading
        threading.Thread(target=self._accept, daemon=True).start()

    def _accept(self):
        while True:
            try:
                self.clients.append(self.server.accept()[0])
            except OSError:
                return

    def close(self):
        """Rerun's client then sees the connection end and lets go of the recording."""
        self.server.close()
        for client in self.clients:
            client.close()


def test_a_viewer_that_takes_nothing_never_holds_the_solver_and_is_given_up(tmp_path, pinned_grid):
    from pipeline.stages.live_view import LiveView
    from pipeline.stages.simulate import run_to_log

    hole, lines = BlackHole(), []
    view = LiveView([f"rerun+http://127.0.0.1:{hole.port}/proxy"], warn=lines.append, stall_s=2.0)
    view.start(tmp_path / "l.mcap", "l", 36)
    with open(tmp_path / "l.mcap", "wb") as stream:  # every on_frame returned although the viewer took nothing
        result = run_to_log(pinned_grid(6, 5000), "test", 400, LogWriter(stream), on_frame=view.on_frame)
    view.close(tmp_path / "l.mcap")
    hole.close()
    assert result.frames_written == 400 and open_log(tmp_path / "l.mcap").frame_count == 400
    assert len(lines) == 1 and "live view lost" in lines[0] and view.lost is not None
    assert view.dropped > 0 or view.sent < 400  # frames left the view, never the log
    assert view.stuck  # the command leaves with os._exit: rerun would wait for this viewer at exit


def test_after_a_viewer_that_took_nothing_a_recording_still_starts(tmp_path):
    """The abandoned recording of the test above must not block the next one in this process (a replay)."""
    import rerun as rr

    from pipeline.stages.rerun_stream import new_recording
    rec = new_recording()
    rec.set_sinks(rr.FileSink(tmp_path / "x.rrd"))
    rec.log("/x", rr.Points3D([[0.0, 0.0, 0.0]]))
    rec.flush(timeout_sec=10)
    assert (tmp_path / "x.rrd").stat().st_size > 0
