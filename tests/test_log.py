"""Stage 1's log: self-describing MCAP, read by the index, nothing lost on faults (issue: MCAP log)."""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory

from schemas.log import TOPIC_FRAME, TOPIC_STATS, LogError, frame_time_ns, open_log
from sim import Simulator, build_model
from tests.conftest import REPO, reference_scene, run_cli

SMALL = ["--set", "cloth.num_width_points=12", "--set", "cloth.num_height_points=12",
         "--set", "cloth.pinned=[[0, 0], [11, 0]]"]


@pytest.fixture(scope="module")
def small_log(tmp_path_factory):
    path = tmp_path_factory.mktemp("log") / "pinned2.mcap"
    result = run_cli("simulate", "pinned2", "--frames", "40", "--out", str(path), "--quiet", *SMALL)
    assert result.returncode == 0, result.stderr
    return path


def test_summary_line(small_log, tmp_path):
    result = run_cli("simulate", "pinned2", "--frames", "5", "--out", str(tmp_path / "a.mcap"), "--quiet", *SMALL)
    line = result.stdout.strip()
    assert "5 frames" in line and "real time" in line and "MB" in line and "s wall" in line


def test_frames_equal_the_solver_state(small_log):
    log = open_log(small_log)
    assert log.finalised and not log.recovered and log.frame_count == 40
    assert log.run["status"] == "complete"
    scene = reference_scene("pinned2", "cloth.num_width_points=12", "cloth.num_height_points=12",
                            "cloth.pinned=[[0, 0], [11, 0]]")
    assert log.scene == scene
    for frame, logged in zip(Simulator(build_model(scene)).frames(40), log.frames()):
        assert logged.frame == frame.index and logged.sim_time == frame.sim_time
        assert np.array_equal(logged.positions, frame.positions.astype(np.float32))
        assert np.array_equal(logged.normals, frame.normals.astype(np.float32))
    assert np.allclose(np.linalg.norm(log.frame(39).normals, axis=1), 1.0, atol=1e-6)
    assert log.topology.triangles.shape == (2 * 11 * 11, 3) and log.topology.uvs.shape == (144, 2)
    assert sorted(log.topology.pinned.tolist()) == [0, 11]


def test_any_mcap_tool_decodes_it_from_the_embedded_schemas(small_log):
    """Decode with mcap-protobuf-support alone: the channel schemas carry the FileDescriptorSet."""
    with open(small_log, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        summary = reader.get_summary()
        topics = {c.topic: summary.schemas[c.schema_id] for c in summary.channels.values()}
        assert set(topics) == {"/scene", "/cloth/topology", "/cloth/frame", "/solver/stats"}
        assert all(s.encoding == "protobuf" and s.name.startswith("clothsim.") for s in topics.values())
        assert all(c.message_encoding == "protobuf" for c in summary.channels.values())
        frames = [(m.log_time, m.publish_time, d) for _, _, m, d in reader.iter_decoded_messages(topics=[TOPIC_FRAME])]
    assert len(frames) == 40
    for log_time, publish_time, decoded in frames:
        assert log_time == publish_time == frame_time_ns(decoded.frame, 90)
        assert len(decoded.positions) == 144 * 3 * 4
    assert frames[0][0] == 0


def test_fetch_by_index_and_by_time(small_log):
    log = open_log(small_log)
    assert log.frame(17).frame == 17
    assert [f.frame for f in log.frames(5, 20, 5)] == [5, 10, 15]
    assert [f.frame for f in log.frames_between(0.1, 0.2)] == list(range(9, 19))
    assert log.stats(3)["substeps"] == 30 and log.stats(0)["substeps"] == 0
    with pytest.raises(IndexError):
        log.frame(40)
    assert log.duration == pytest.approx(39 / 90)


def test_reruns_give_byte_identical_message_data(tmp_path):
    paths = [tmp_path / f"run{i}.mcap" for i in range(2)]
    procs = [subprocess.Popen([sys.executable, "-m", "pipeline", "simulate", "selfCollision", "--frames", "25",
                               "--out", str(p), "--quiet", *SMALL[:4]], cwd=REPO, stdout=subprocess.DEVNULL,
                              stderr=subprocess.PIPE) for p in paths]  # two at once, too: they must not interfere
    assert all(p.wait(timeout=300) == 0 for p in procs)

    def messages(path):
        with open(path, "rb") as f:
            out = []
            for _, channel, message in make_reader(f).iter_messages():
                data = message.data
                if channel.topic == TOPIC_STATS:  # wall time is the one field that may differ
                    from schemas.messages import SolverStats
                    stats = SolverStats.FromString(data)
                    stats.wall_time = 0
                    data = stats.SerializeToString(deterministic=True)
                out.append((channel.topic, message.log_time, data))
            return out
    assert messages(paths[0]) == messages(paths[1])


def test_existing_log_is_kept_without_force(small_log):
    before = small_log.read_bytes()
    result = run_cli("simulate", "pinned2", "--frames", "2", "--out", str(small_log), *SMALL)
    assert result.returncode == 2 and "--force" in result.stderr and "Traceback" not in result.stderr
    assert small_log.read_bytes() == before


def test_unwritable_output_is_a_clear_error(tmp_path):
    for target in ("/proc/clothsim/x.mcap", str(tmp_path / "conftest_file" / "x.mcap")):
        (tmp_path / "conftest_file").write_text("a file where a directory should be")
        result = run_cli("simulate", "pinned2", "--frames", "2", "--out", target, *SMALL)
        assert result.returncode != 0 and "cannot write" in result.stderr and "Traceback" not in result.stderr


def test_read_only_directory_is_a_clear_error(tmp_path):
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o555)
    try:
        if os.access(ro, os.W_OK):
            pytest.skip("running as a user who can write anywhere (root): read-only dirs do not stop us")
        result = run_cli("simulate", "pinned2", "--frames", "2", "--out", str(ro / "x.mcap"), *SMALL)
        assert result.returncode != 0 and "cannot write" in result.stderr and "Traceback" not in result.stderr
    finally:
        ro.chmod(0o755)


def test_full_disk_is_a_clear_error_and_not_passed_off_as_complete(tmp_path):
    out = tmp_path / "full.mcap"
    cmd = (f"ulimit -f 64; exec {sys.executable} -m pipeline simulate pinned2 --frames 200 "
           f"--out {out} --quiet")  # 64 KiB of file: the header fits, the frames do not
    result = subprocess.run(["bash", "-c", cmd], cwd=REPO, capture_output=True, text=True, timeout=300)
    assert result.returncode == 1, result.stderr
    assert "write failed" in result.stderr and "incomplete" in result.stderr
    assert "Traceback" not in result.stderr and len(result.stderr.strip().splitlines()) == 1
    log = open_log(out)
    assert log.recovered and not log.finalised and log.run == {}


def _wait_for_frames(path, count, timeout=120):
    deadline = time.time() + timeout
    while time.time() < deadline:
        try:
            if open_log(path).frame_count >= count:
                return
        except (LogError, OSError):
            pass
        time.sleep(0.2)
    raise AssertionError(f"{path} never reached {count} frames")


def _start_long_run(out):
    return subprocess.Popen([sys.executable, "-m", "pipeline", "simulate", "pinned2", "--frames", "100000",
                             "--out", str(out), "--quiet"], cwd=REPO, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)


def test_ctrl_c_finalises_the_log_and_exits_130(tmp_path):
    out = tmp_path / "interrupted.mcap"
    proc = _start_long_run(out)
    _wait_for_frames(out, 20)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert "interrupted" in err and "Traceback" not in err
    log = open_log(out)
    assert log.finalised and log.run["status"] == "interrupted"
    assert log.frame_count == int(log.run["frames"]) >= 20
    last = log.frame(log.frame_count - 1)
    assert np.isfinite(last.positions).all()


def test_sigkill_leaves_a_log_the_reader_recovers(tmp_path):
    out = tmp_path / "killed.mcap"
    proc = _start_long_run(out)
    _wait_for_frames(out, 40)
    proc.kill()
    proc.wait(timeout=60)
    log = open_log(out)
    assert log.recovered and not log.finalised and log.frame_count >= 30
    assert log.warnings
    expected = Simulator(build_model(reference_scene("pinned2"))).frames(log.frame_count)
    for frame in expected:
        if frame.index == log.frame_count - 1:
            assert np.array_equal(log.frame(frame.index).positions, frame.positions.astype(np.float32))
    info = run_cli("info", str(out))
    assert info.returncode == 0 and "recovered" in info.stdout
    again = run_cli("simulate", "pinned2", "--frames", "3", "--out", str(out), "--force", "--quiet")
    assert again.returncode == 0 and open_log(out).finalised  # rerunning works


def test_divergence_stops_with_exit_3_and_keeps_only_good_frames(tmp_path):
    out = tmp_path / "diverged.mcap"
    result = run_cli("simulate", "pinned2", "--frames", "200", "--out", str(out), *SMALL,
                     "--set", "cloth.ks=5e7", "--set", "simulation.simulation_steps=1")
    assert result.returncode == 3, result.stderr
    assert "diverged at frame" in result.stderr and "substeps" in result.stderr
    assert "Traceback" not in result.stderr
    log = open_log(out)
    assert log.finalised and log.run["status"] == "diverged" and 0 < log.frame_count < 200
    for frame in log.frames():
        assert np.isfinite(frame.positions).all() and np.isfinite(frame.normals).all()


def test_memory_stays_flat_whatever_the_frame_count(tmp_path):
    import tracemalloc
    from schemas.log import LogWriter
    model = build_model(reference_scene("pinned2"))
    peaks = []
    for count in (20, 200):
        tracemalloc.start()
        with open(tmp_path / f"m{count}.mcap", "wb") as f:
            writer = LogWriter(f)
            writer.write_header(reference_scene("pinned2"), {}, "x", {}, 50, 50, model.triangles, model.uvs, [])
            stats = dict.fromkeys(["substeps", "wall_time", "kinetic_energy", "max_strain",
                                   "constraint_corrections", "object_contacts", "self_contacts"], 0)
            rng = np.random.default_rng(0)
            for i in range(count):
                writer.write_frame(i, i / 90, rng.random((2500, 3)), rng.random((2500, 3)), stats)
            writer.close()
        peaks.append(tracemalloc.get_traced_memory()[1])
        tracemalloc.stop()
    assert peaks[1] < 1.5 * peaks[0], peaks


@pytest.mark.parametrize("damage", ["empty", "garbage", "truncated_header", "flipped"])
def test_damaged_logs_give_a_clear_error_or_what_is_readable(small_log, tmp_path, damage):
    data = bytearray(small_log.read_bytes())
    bad = tmp_path / f"{damage}.mcap"
    if damage == "empty":
        data = b""
    elif damage == "garbage":
        data = b"not an mcap file at all" * 10
    elif damage == "truncated_header":
        data = data[:200]
    elif damage == "flipped":
        rng = np.random.default_rng(3)
        for i in rng.integers(len(data) // 3, len(data) - 200, 40):
            data[i] ^= 0xFF
    bad.write_bytes(bytes(data))
    result = run_cli("info", str(bad))
    assert "Traceback" not in result.stderr
    if result.returncode == 0:
        assert "warning" in result.stdout or "finalised" in result.stdout
    else:
        assert result.returncode == 2 and str(bad) in result.stderr


def test_wrong_schema_mcap_is_rejected(tmp_path):
    from mcap.writer import Writer
    path = tmp_path / "other.mcap"
    with open(path, "wb") as f:
        w = Writer(f)
        w.start()
        sid = w.register_schema("other.Thing", "jsonschema", b"{}")
        cid = w.register_channel("/scene", "json", sid)
        w.add_message(cid, 0, b'{"hello": 1}', 0)
        w.finish()
    with pytest.raises(LogError, match="does not decode|not a clothsim log"):
        open_log(path)
