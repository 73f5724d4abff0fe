"""`clothsim simulate` end to end: its summary line, reruns, and every fault it meets (an existing or
unwritable output, a full disk, Ctrl-C, SIGKILL, divergence): one clear line, the right exit code, and a log
that says what happened."""
from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
from mcap.reader import make_reader

from schemas.log import TOPIC_STATS, LogError, open_log
from schemas.messages import SolverStats
from sim import Simulator, build_model

SMALL = ["--set", "cloth.num_width_points=12", "--set", "cloth.num_height_points=12",
         "--set", "cloth.pinned=[[0, 0], [11, 0]]"]

# each fault is staged once and looked at by several tests; the fixtures it needs are function-scoped, so the
# module keeps the staged runs here, and the group keeps them on one worker
pytestmark = pytest.mark.xdist_group("simulate_faults")


@pytest.fixture(scope="module")
def _staged():
    return {}


def _once(staged, name, stage):
    if name not in staged:
        staged[name] = stage()
    return staged[name]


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


def _start_long_run(out, repo):
    return subprocess.Popen([sys.executable, "-m", "pipeline", "simulate", "pinned2", "--frames", "100000",
                             "--out", str(out), "--quiet"], cwd=repo, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)


def test_summary_line(tmp_path, run_cli):
    result = run_cli("simulate", "pinned2", "--frames", "5", "--out", str(tmp_path / "a.mcap"), "--quiet", *SMALL)
    line = result.stdout.strip()
    assert "5 frames" in line and "real time" in line and "MB" in line and "s wall" in line


def test_reruns_give_byte_identical_message_data(tmp_path, repo):
    """Also with the log written on a thread of its own (--log-thread) in the second run."""
    paths = [tmp_path / f"run{i}.mcap" for i in range(2)]
    procs = [subprocess.Popen([sys.executable, "-m", "pipeline", "simulate", "selfCollision", "--frames", "25",
                               "--out", str(p), "--quiet", *SMALL[:4], *(["--log-thread"] if i else [])], cwd=repo,
                              stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
             for i, p in enumerate(paths)]  # two at once, too: they must not interfere
    assert all(p.wait(timeout=300) == 0 for p in procs)

    def messages(path):
        with open(path, "rb") as f:
            out = []
            for _, channel, message in make_reader(f).iter_messages():
                data = message.data
                if channel.topic == TOPIC_STATS:  # wall time is the one field that may differ
                    stats = SolverStats.FromString(data)
                    stats.wall_time = 0
                    data = stats.SerializeToString(deterministic=True)
                out.append((channel.topic, message.log_time, data))
            return out
    assert messages(paths[0]) == messages(paths[1])


def test_existing_log_is_kept_without_force(tmp_path, run_cli):
    log = tmp_path / "existing.mcap"
    assert run_cli("simulate", "pinned2", "--frames", "2", "--out", str(log), "--quiet", *SMALL).returncode == 0
    before = log.read_bytes()
    result = run_cli("simulate", "pinned2", "--frames", "2", "--out", str(log), *SMALL)
    assert result.returncode == 2 and "--force" in result.stderr and "Traceback" not in result.stderr
    assert log.read_bytes() == before


@pytest.mark.parametrize("where", ["under /proc", "under a file"])
def test_unwritable_output_is_a_clear_error(tmp_path, run_cli, where):
    (tmp_path / "conftest_file").write_text("a file where a directory should be")
    target = "/proc/clothsim/x.mcap" if where == "under /proc" else str(tmp_path / "conftest_file" / "x.mcap")
    result = run_cli("simulate", "pinned2", "--frames", "2", "--out", target, *SMALL)
    assert result.returncode != 0 and "cannot write" in result.stderr and "Traceback" not in result.stderr


def test_read_only_directory_is_a_clear_error(tmp_path, run_cli):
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


@pytest.fixture
def full_disk(_staged, tmp_path_factory, repo):
    """(CompletedProcess, log path) of pinned2 run with room for 64 KiB of file: the header fits, the frames
    do not."""
    def stage():
        out = tmp_path_factory.mktemp("full") / "full.mcap"
        cmd = f"ulimit -f 64; exec {sys.executable} -m pipeline simulate pinned2 --frames 200 --out {out} --quiet"
        return subprocess.run(["bash", "-c", cmd], cwd=repo, capture_output=True, text=True, timeout=300), out
    return _once(_staged, "full_disk", stage)


def test_full_disk_is_a_clear_error(full_disk):
    result, _ = full_disk
    assert result.returncode == 1, result.stderr
    assert "write failed" in result.stderr and "incomplete" in result.stderr
    assert "Traceback" not in result.stderr and len(result.stderr.strip().splitlines()) == 1


def test_full_disk_is_not_passed_off_as_complete(full_disk):
    log = open_log(full_disk[1])
    assert log.recovered and not log.finalised and log.run == {}


@pytest.fixture
def interrupted(_staged, tmp_path_factory, repo):
    """(exit code, stderr, log path) of a long run sent SIGINT after 20 frames."""
    def stage():
        out = tmp_path_factory.mktemp("interrupted") / "interrupted.mcap"
        proc = _start_long_run(out, repo)
        _wait_for_frames(out, 20)
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=60)
        return proc.returncode, err, out
    return _once(_staged, "interrupted", stage)


def test_ctrl_c_exits_130_with_one_word(interrupted):
    code, err, _ = interrupted
    assert code == 130, err
    assert "interrupted" in err and "Traceback" not in err


def test_ctrl_c_finalises_the_log_with_every_frame_written(interrupted):
    log = open_log(interrupted[2])
    assert log.finalised and log.run["status"] == "interrupted"
    assert log.frame_count == int(log.run["frames"]) >= 20
    last = log.frame(log.frame_count - 1)
    assert np.isfinite(last.positions).all()


@pytest.fixture
def killed_log(_staged, tmp_path_factory, repo):
    """A long run's log, SIGKILLed after 40 frames. Read it; tests that write copy it first."""
    def stage():
        out = tmp_path_factory.mktemp("killed") / "killed.mcap"
        proc = _start_long_run(out, repo)
        _wait_for_frames(out, 40)
        proc.kill()
        proc.wait(timeout=60)
        return out
    return _once(_staged, "killed", stage)


def test_sigkill_leaves_a_log_the_reader_recovers(killed_log):
    log = open_log(killed_log)
    assert log.recovered and not log.finalised and log.frame_count >= 30
    assert log.warnings


def test_frames_recovered_after_sigkill_are_the_solvers(killed_log, reference_scene):
    log = open_log(killed_log)
    expected = Simulator(build_model(reference_scene("pinned2"))).frames(log.frame_count)
    for frame in expected:
        assert np.array_equal(log.frame(frame.index).positions, frame.positions.astype(np.float32)), frame.index


WIDE = ["--set", "cloth.num_width_points=96", "--set", "cloth.num_height_points=96",
        "--set", "cloth.pinned=[[0, 0], [95, 0]]", "--set", "simulation.self_collision=false"]


@pytest.fixture
def killed_while_writing(_staged, tmp_path_factory, repo):
    """A 96x96 run (220 kB frames: the writer thread compresses a chunk every few frames) SIGKILLed as soon
    as its first chunk of frames is on the disk, with the writer thread busy on the next ones."""
    def stage():
        out = tmp_path_factory.mktemp("killed-writing") / "killed.mcap"
        proc = subprocess.Popen([sys.executable, "-m", "pipeline", "simulate", "pinned2", "--frames", "100000",
                                 "--out", str(out), "--quiet", "--log-thread", *WIDE], cwd=repo,
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        _wait_for_frames(out, 1)
        proc.kill()
        proc.wait(timeout=60)
        return out
    return _once(_staged, "killed-writing", stage)


def test_a_run_killed_mid_write_keeps_every_complete_frame(killed_while_writing, reference_scene):
    log = open_log(killed_while_writing)
    assert log.recovered and log.frame_count >= 1
    overrides = [o for o in WIDE if o != "--set"]
    expected = Simulator(build_model(reference_scene("pinned2", *overrides))).frames(log.frame_count)
    for frame in expected:  # frames 0..k in order, each the solver's to the last bit of float32
        assert np.array_equal(log.frame(frame.index).positions, frame.positions.astype(np.float32)), frame.index


def test_info_says_a_killed_log_was_recovered(killed_log, run_cli):
    info = run_cli("info", str(killed_log))
    assert info.returncode == 0 and "recovered" in info.stdout


def test_a_killed_log_can_be_overwritten_with_force(killed_log, tmp_path, run_cli):
    out = tmp_path / "killed.mcap"
    shutil.copy(killed_log, out)
    again = run_cli("simulate", "pinned2", "--frames", "3", "--out", str(out), "--force", "--quiet")
    assert again.returncode == 0 and open_log(out).finalised  # rerunning works


@pytest.fixture
def diverged(_staged, tmp_path_factory, run_cli):
    """(CompletedProcess, log path) of a 12x12 pinned2 far too stiff for one substep a frame."""
    def stage():
        out = tmp_path_factory.mktemp("diverged") / "diverged.mcap"
        return run_cli("simulate", "pinned2", "--frames", "200", "--out", str(out), *SMALL,
                       "--set", "cloth.ks=5e7", "--set", "simulation.simulation_steps=1"), out
    return _once(_staged, "diverged", stage)


def test_divergence_stops_with_exit_3_naming_the_frame(diverged):
    result, _ = diverged
    assert result.returncode == 3, result.stderr
    assert "diverged at frame" in result.stderr and "substeps" in result.stderr
    assert "Traceback" not in result.stderr


def test_divergence_keeps_only_good_frames(diverged):
    log = open_log(diverged[1])
    assert log.finalised and log.run["status"] == "diverged" and 0 < log.frame_count < 200
    for frame in log.frames():
        assert np.isfinite(frame.positions).all() and np.isfinite(frame.normals).all()
