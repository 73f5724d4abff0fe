"""Options the other tests do not reach, each by what it does: --version, info's numbers and --json and
--no-verify, simulate's --integrator, --threads and default log path, study --no-stability and --replot, and
sweep --render-arg. Expected values come from the inputs (the scene file, pyproject.toml, the golden logs'
16x16 grid and 75 frames, the file's own size), not from running the code."""
from __future__ import annotations

import csv
import json
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from pipeline.cli.main import main
from schemas.log import open_log
from schemas.scene import load_scene
from sim import Simulator, build_model

TINY = ["--set", "cloth.num_width_points=6", "--set", "cloth.num_height_points=6",
        "--set", "cloth.pinned=[[0,0],[5,0]]"]


def test_version_is_the_packages(run_cli, repo):
    version = re.search(r'^version = "(.+)"$', (repo / "pyproject.toml").read_text(), re.M).group(1)
    result = run_cli("--version")
    assert result.returncode == 0 and result.stdout == f"clothsim {version}\n"


# --- info --------------------------------------------------------------------------------------------------
def test_info_prints_the_logs_numbers(run_cli, golden_dir):
    """The golden sphere log: the reference's sphere.json (90 fps, 30 substeps, one sphere) at 16x16 for 75
    frames."""
    path = golden_dir / "sphere.mcap"
    result = run_cli("info", str(path))
    assert result.returncode == 0, result.stderr
    lines = {line.split()[0]: line for line in result.stdout.splitlines()[1:]}
    head = result.stdout.splitlines()[0]
    assert head == f"{path}  ({path.stat().st_size / 1e6:.2f} MB, log schema v1, finalised)"
    assert "16x16 cloth, 1 sphere(s), 0 plane(s)" in lines["scene"]
    assert f"verlet, 30 substeps/frame, dt {1 / (90 * 30):.3g} s" in lines["solver"]
    assert "self-collision reference, springs structural, shearing, bending" in lines["solver"]
    assert lines["frames"].split() == ["frames", "75", "at", "90", "fps,", "t", "=", "0", "..", f"{74 / 90:.3f}",
                                       "s"]
    assert lines["run"].split() == ["run", "complete"]
    assert "warning" not in lines


def test_info_json_holds_the_same_numbers(run_cli, golden_dir):
    path = golden_dir / "pinned2.mcap"
    result = run_cli("info", str(path), "--json")
    assert result.returncode == 0, result.stderr
    d = json.loads(result.stdout)
    assert (d["grid"], d["frames"], d["frames_per_sec"]) == ([16, 16], 75, 90.0)
    assert d["time_span"] == pytest.approx([0.0, 74 / 90], rel=1e-12)
    assert (d["spheres"], d["planes"], d["schema_version"], d["state"]) == (0, 0, 1, "finalised")
    assert d["size_bytes"] == path.stat().st_size and d["path"] == str(path)
    assert d["solver"]["substeps"] == 30 and d["solver"]["dt"] == pytest.approx(1 / 2700, rel=1e-12)
    assert d["solver"]["integrator"] == "verlet" and d["solver"]["stretch_limit"] == pytest.approx(1.1)
    assert d["run"]["status"] == "complete" and d["warnings"] == []


def test_info_no_verify_trusts_the_index(run_cli, golden_dir, tmp_path):
    """A flipped byte inside a frame chunk: info reads every chunk and reports it; --no-verify reads only the
    index and the header, so it cannot see it."""
    data = bytearray((golden_dir / "pinned2.mcap").read_bytes())
    data[len(data) // 2] ^= 0xFF
    path = tmp_path / "flipped.mcap"
    path.write_bytes(bytes(data))
    checked = run_cli("info", str(path))
    trusted = run_cli("info", str(path), "--no-verify")
    assert checked.returncode == trusted.returncode == 0
    assert "damaged" in checked.stdout.splitlines()[0] and "is corrupt (CRCValidationError)" in checked.stdout
    assert "damaged" not in trusted.stdout and "warning" not in trusted.stdout


# --- simulate ----------------------------------------------------------------------------------------------
def test_simulate_integrator_overrides_the_scene(tmp_path, run_cli):
    """--integrator beats simulation.integrator, and the frames are that integrator's own."""
    path = tmp_path / "x.mcap"
    sets = [*TINY, "--set", "simulation.integrator=implicit"]
    result = run_cli("simulate", "pinned2", "--frames", "4", "--integrator", "xpbd", "--out", str(path),
                     "--quiet", *sets)
    assert result.returncode == 0, result.stderr
    log = open_log(path)
    assert log.solver["integrator"] == "xpbd"
    scene = load_scene("pinned2", [s for s in sets if s != "--set"])[0]
    expected = [f.positions.astype(np.float32) for f in Simulator(build_model(scene), "xpbd").frames(4)]
    other = [f.positions.astype(np.float32) for f in Simulator(build_model(scene), "implicit").frames(4)]
    got = [f.positions for f in log.frames()]
    assert all(np.array_equal(a, b) for a, b in zip(got, expected))
    assert not np.array_equal(got[-1], other[-1])


THREADS = ("import sys, numba; from pipeline.cli.main import main; code = main(sys.argv[1:]); "
           "print('threads', numba.get_num_threads()); sys.exit(code)")


@pytest.mark.parametrize("count", [0, 3])
def test_threads_outside_the_range_is_one_line_and_exit_2(count, tmp_path, run_cli):
    path = tmp_path / "t.mcap"
    result = run_cli("simulate", "pinned2", "--frames", "2", "--threads", str(count), "--out", str(path),
                     *TINY, env={"NUMBA_NUM_THREADS": "2"})
    assert result.returncode == 2 and not path.exists()
    assert result.stderr.strip() == f"clothsim simulate: error: --threads: must be 1..2 (NUMBA_NUM_THREADS), " \
                                    f"got {count}"


def test_threads_set_numbas_count_and_keep_the_trajectory(tmp_path, repo):
    """One thread and two give the same frames bit for bit (the loops are the same arithmetic)."""
    logs = []
    for count in (1, 2):
        path = tmp_path / f"t{count}.mcap"
        result = subprocess.run([sys.executable, "-c", THREADS, "simulate", "pinned2", "--frames", "6",
                                 "--threads", str(count), "--out", str(path), "--quiet", *TINY],
                                capture_output=True, text=True, cwd=repo, timeout=300,
                                env={**os.environ, "NUMBA_NUM_THREADS": "2"})
        assert result.returncode == 0, result.stderr
        assert result.stdout.splitlines()[-1] == f"threads {count}"
        logs.append(open_log(path))
    for a, b in zip(logs[0].frames(), logs[1].frames()):
        assert np.array_equal(a.positions, b.positions)


def test_the_default_log_path_is_out_logs_scene(tmp_path, run_cli):
    """Relative to where the command runs, named after the scene file; a second run keeps the first log."""
    scene_file = tmp_path / "my_scene.json"
    scene_file.write_text((Path(__file__).parents[2] / "scenes" / "pinned2.json").read_text())
    first = run_cli("simulate", "my_scene.json", "--frames", "2", "--quiet", *TINY, cwd=tmp_path)
    assert first.returncode == 0, first.stderr
    made = tmp_path / "out" / "logs" / "my_scene.mcap"
    assert first.stdout.startswith(f"{made.relative_to(tmp_path)}: 2 frames")
    assert open_log(made).frame_count == 2
    builtin = run_cli("simulate", "pinned2", "--frames", "3", "--quiet", *TINY, cwd=tmp_path)
    assert builtin.returncode == 0 and open_log(tmp_path / "out" / "logs" / "pinned2.mcap").frame_count == 3
    before = made.read_bytes()
    again = run_cli("simulate", "my_scene.json", "--frames", "5", "--quiet", *TINY, cwd=tmp_path)
    assert again.returncode == 2 and "already exists (use --force to overwrite)" in again.stderr
    assert made.read_bytes() == before


# --- study -------------------------------------------------------------------------------------------------
STUDY = ["study", "--quiet", "--cases", "pinned2", "--integrators", "verlet", "--substeps", "4,8", "--grid", "6",
         "--duration", "0.1", "--reference-substeps", "32", "--workers", "1"]


def test_study_no_stability_then_replot_redraws_without_running(tmp_path, capsys):
    assert main([*STUDY, "--no-stability", "--out", str(tmp_path)]) == 0
    with (tmp_path / "results.csv").open() as f:
        sections = {r["section"] for r in csv.DictReader(f)}
    assert "stability" not in sections and "study" in sections
    assert not (tmp_path / "stability_map.png").exists()
    results = (tmp_path / "results.csv").read_bytes()
    (tmp_path / "error_vs_cost.png").unlink()
    capsys.readouterr()
    # --replot with options that would make a different, longer study: it reads results.csv instead of running
    assert main(["study", "--replot", "--quiet", "--out", str(tmp_path), "--integrators", "verlet,xpbd"]) == 0
    out = capsys.readouterr().out
    assert "redrawn" in out
    assert (tmp_path / "error_vs_cost.png").read_bytes().startswith(b"\x89PNG")
    assert (tmp_path / "results.csv").read_bytes() == results
    assert not (tmp_path / "stability_map.png").exists()  # none in the results: none drawn


def test_study_replot_without_results_is_one_line(tmp_path, capsys):
    assert main(["study", "--replot", "--quiet", "--out", str(tmp_path / "none")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "results.csv: cannot read for --replot" in err[0]


# --- sweep -------------------------------------------------------------------------------------------------
@pytest.mark.gl
def test_sweep_render_arg_reaches_every_tile(tmp_path):
    """--render-arg=--background=1,0,0 paints every tile's background red (the default is 0.25 grey)."""
    code = main(["sweep", "pinned2", *TINY, "--vary", "cloth.ks=500,5000", "--frame", "2", "--size", "48x36",
                 "--render-arg=--background=1,0,0", "--workers", "1", "--out", str(tmp_path), "--quiet"])
    assert code == 0
    tiles = sorted((tmp_path / "tiles").glob("*.png"))
    assert len(tiles) == 2
    for tile in tiles:
        assert tuple(np.asarray(Image.open(tile).convert("RGB"))[0, 0]) == (255, 0, 0)


def test_study_replot_of_another_case_is_one_line(tmp_path, capsys):
    """A results.csv of pinned2 replotted as the default cases' study would draw nothing: say so."""
    assert main([*STUDY, "--no-stability", "--out", str(tmp_path)]) == 0
    capsys.readouterr()
    assert main(["study", "--replot", "--quiet", "--out", str(tmp_path), "--cases", "sphere"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "no study of sphere" in err[0] and "(it holds pinned2)" in err[0], err
