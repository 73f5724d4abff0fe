"""Replacing an output never loses it: racing `simulate --force` runs leave one whole log, and a run that is
killed, diverges or fails leaves the old log (render's folder, export's file) byte for byte as it was."""
from __future__ import annotations

import hashlib
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from pipeline.stages.outputs import SideOutput, side_name, swap_folder
from schemas.log import open_log
from schemas.scene import resize_overrides

REPO = Path(__file__).resolve().parents[2]
GOLDEN = REPO / "tests" / "golden"
TINY = [arg for o in resize_overrides("pinned2", 8) for arg in ("--set", o)]


def cli(run_cli, *args):
    return run_cli(*map(str, args))


def clothsim(*args) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "pipeline", *map(str, args)], cwd=REPO, text=True,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, env={**os.environ, "PYTHONUNBUFFERED": "1"})


def digest(path: Path) -> dict:
    """name -> sha256 of a file, or of every file in a folder."""
    files = sorted(path.rglob("*")) if path.is_dir() else [path]
    return {str(f.relative_to(path) if path.is_dir() else f.name): hashlib.sha256(f.read_bytes()).hexdigest()
            for f in files if f.is_file()}


def side_files(folder: Path, target: str) -> list:
    return sorted(folder.glob(f".{Path(target).stem}.*.part*"))


def kill_once(process: subprocess.Popen, ready, timeout: float = 120) -> None:
    """SIGKILL `process` as soon as ready() holds; it must still be running then."""
    deadline = time.monotonic() + timeout
    while not ready():
        assert process.poll() is None, process.communicate()
        assert time.monotonic() < deadline
        time.sleep(0.01)
    process.send_signal(signal.SIGKILL)
    process.wait(30)
    assert process.returncode == -signal.SIGKILL


@pytest.mark.slow
def test_twenty_races_of_two_force_runs_each_leave_one_whole_log(tmp_path):
    target = tmp_path / "same.mcap"
    for race in range(20):  # the first race is for a new path, the others replace the log the last one left
        runs = [clothsim("simulate", "pinned2", *TINY, "--frames", 30, "--out", target, "--force", "--quiet")
                for _ in range(2)]
        for run in runs:
            out, err = run.communicate(timeout=300)
            assert run.returncode == 0, err
            assert "30 frames" in out
        log = open_log(target)
        assert log.finalised and not log.recovered and not log.warnings, (race, log.warnings)
        assert log.frame_count == 30 and log.run["status"] == "complete" and log.run["frames"] == "30"
        assert log.verify() == []
        assert side_files(tmp_path, "same.mcap") == []  # each side log became the target or was never needed


@pytest.mark.slow
def test_a_force_run_killed_mid_way_leaves_the_old_log_byte_for_byte(tmp_path, run_cli):
    target = tmp_path / "good.mcap"
    assert cli(run_cli, "simulate", "pinned2", *TINY, "--frames", 10, "--out", target).returncode == 0
    before = digest(target)
    run = clothsim("simulate", "pinned2", *TINY, "--frames", 100_000, "--out", target, "--force", "--quiet")
    kill_once(run, lambda: any(p.stat().st_size > 200_000 for p in side_files(tmp_path, "good.mcap")))
    assert digest(target) == before
    partial, = side_files(tmp_path, "good.mcap")  # the killed run's own log, under its own name
    info = cli(run_cli, "info", partial)
    assert info.returncode == 0 and "recovered" in info.stdout and "run did not finish" in info.stdout
    assert open_log(partial).frame_count > 10
    info = cli(run_cli, "info", target)  # the old log, which points at the partial one beside it
    assert info.returncode == 0 and f"beside it {partial}:" in info.stdout and "finalised" in info.stdout


def test_a_diverged_force_run_leaves_the_old_log_and_says_where_its_own_is(tmp_path, run_cli):
    target = tmp_path / "good.mcap"
    assert cli(run_cli, "simulate", "pinned2", *TINY, "--frames", 10, "--out", target).returncode == 0
    before = digest(target)
    result = cli(run_cli, "simulate", "pinned2", *TINY, "--frames", 200, "--out", target, "--force", "--quiet",
                     "--set", "cloth.ks=5e7", "--set", "simulation.simulation_steps=1")
    assert result.returncode == 3, result.stderr
    assert digest(target) == before
    partial, = side_files(tmp_path, "good.mcap")
    assert f"{target} is left as it was; this run's diverged log is {partial}" in result.stderr
    assert open_log(partial).run["status"] == "diverged"


def test_simulate_without_force_still_refuses_an_existing_log(tmp_path, run_cli):
    target = tmp_path / "good.mcap"
    target.write_bytes(b"mine")
    result = cli(run_cli, "simulate", "pinned2", *TINY, "--frames", 3, "--out", target)
    assert result.returncode == 2 and "already exists (use --force" in result.stderr
    assert target.read_bytes() == b"mine" and side_files(tmp_path, "good.mcap") == []


@pytest.mark.slow
@pytest.mark.gl
def test_render_killed_over_an_earlier_folder_leaves_it_byte_for_byte(tmp_path, run_cli):
    folder = tmp_path / "frames"
    common = ["render", GOLDEN / "pinned2.mcap", "--shader", "normal", "--out", folder, "--quiet"]
    assert cli(run_cli, *common, "--frames", "0:3", "--size", "32x24").returncode == 0
    before = digest(folder)
    assert sorted(before) == ["frame_00000.png", "frame_00001.png", "frame_00002.png"]
    run = clothsim(*common, "--size", "640x480", "--msaa", 4)  # all 75 frames, slowly
    kill_once(run, lambda: any(len(list(p.iterdir())) > 2 for p in side_files(tmp_path, "frames")))
    assert digest(folder) == before
    assert cli(run_cli, *common, "--frames", "0:2", "--size", "32x24").returncode == 0  # replaced whole:
    assert sorted(digest(folder)) == ["frame_00000.png", "frame_00001.png"]  # no frame of the earlier render


@pytest.mark.slow
def test_export_force_killed_mid_way_leaves_the_earlier_export_byte_for_byte(tmp_path, run_cli):
    log = tmp_path / "long.mcap"
    assert cli(run_cli, "simulate", "pinned2", *TINY, "--frames", 3000, "--out", log, "--quiet").returncode == 0
    target = tmp_path / "long.usda"
    assert cli(run_cli, "export", log, "--format", "usd", "--out", target, "--frames", "0:3").returncode == 0
    before = digest(target)
    run = clothsim("export", log, "--format", "usd", "--out", target, "--force", "--quiet")
    kill_once(run, lambda: bool(side_files(tmp_path, "long.usda")))
    assert digest(target) == before


def test_a_folder_is_swapped_whole_and_a_side_output_is_removed_unless_committed(tmp_path):
    target = tmp_path / "out"
    target.mkdir()
    (target / "old.txt").write_text("old")
    new = side_name(target)
    new.mkdir()
    (new / "new.txt").write_text("new")
    swap_folder(new, target)
    assert [p.name for p in target.iterdir()] == ["new.txt"] and not new.exists()
    with SideOutput(tmp_path / "table.csv") as out:
        out.path.write_text("half")
    assert list(tmp_path.iterdir()) == [target]  # not committed: gone, and no table.csv
    assert side_name(tmp_path / "a.png") != side_name(tmp_path / "a.png")  # unique even in one process
    assert side_name(tmp_path / "a.png").suffix == ".png"
