"""clothsim sweep: variants and their names, the cache, local workers against a Dask LocalCluster, failures."""
from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from pipeline.cli.main import main
from pipeline.errors import UserError
from pipeline.experiments.sweep.plan import name_variants, scene_hash
from pipeline.experiments.sweep.report import read_csv
from pipeline.experiments.sweep.spec import build_sweep, expand, parse_vary, preset_names, split_values

pytestmark = pytest.mark.xdist_group("sweep")  # the module's sweeps share fixtures: keep them on one worker

SMALL = ["--set", "cloth.num_width_points=12", "--set", "cloth.num_height_points=12",
         "--set", "cloth.pinned=[[0,0],[11,0]]"]
FOUR = ["pinned2", *SMALL, "--vary", "cloth.ks=500,5000", "--vary", "cloth.density=15,150",
        "--frame", "19", "--size", "96x72"]


def sweep(out: Path, *args: str) -> int:
    return main(["sweep", *args, "--out", str(out), "--quiet"])


def rows(out: Path) -> list:
    with (out / "results.csv").open(newline="") as f:
        return list(csv.DictReader(f))


# --- what a sweep is -----------------------------------------------------------------------------------------

def test_vary_values_keep_brackets_and_link_keys():
    assert split_values('500,5e3,[[0,0],[11,0]],"a,b",top') == [500, 5000.0, [[0, 0], [11, 0]], "a,b", "top"]
    axis = parse_vary("render.sphere_lat,render.sphere_lon=16,128")
    assert axis.keys == ["render.sphere_lat", "render.sphere_lon"] and axis.values == [16, 128]
    assert axis.is_render and axis.name == "sphere_lat"
    for bad in ("cloth.ks", "cloth.ks=", "=1,2", "cloth.ks=1,1", "cloth.ks,render.shader=1,2"):
        with pytest.raises(UserError):
            parse_vary(bad)


def test_combinations_in_order_and_render_axes_share_a_log():
    s = build_sweep("sphere", ["cloth.ks=500,5000", "render.shader=bump,displacement"], frame=3)
    variants = expand(s)
    name_variants(s, variants)
    assert [(v.values["ks"], v.values["shader"]) for v in variants] == \
        [(500, "bump"), (500, "displacement"), (5000, "bump"), (5000, "displacement")]
    assert variants[1].render_args == ["--shader", "displacement"]
    assert variants[0].log_name == variants[1].log_name != variants[2].log_name
    assert len({v.tile_name for v in variants}) == 4
    assert variants[2].log_name.endswith("_ks=5000.mcap")
    assert variants[0].scene["cloth"]["ks"] == 500


def test_an_ad_hoc_sweep_frames_the_cloth_unless_a_view_or_camera_is_given():
    from pipeline.experiments.sweep.plan import tile_args
    framed = build_sweep("pinned2", ["cloth.ks=500,5000"])
    assert "--fit" in tile_args(framed, expand(framed)[0])
    for told in (build_sweep("pinned2", ["cloth.ks=500"], view="top"),
                 build_sweep("pinned2", ["cloth.ks=500"], render_args=["--camera-phi", "60"]),
                 build_sweep("pinned2", ["cloth.ks=500"], render_args=["--camera-distance=3"]),
                 build_sweep("pinned2", ["cloth.ks=500", "render.view=top,side"])):
        assert "--fit" not in tile_args(told, expand(told)[0])
    for name in preset_names():  # the write-up presets keep their own look
        preset = build_sweep(name)
        assert "--fit" not in tile_args(preset, expand(preset)[0]), name


def test_scene_hash_is_the_scene_content():
    from schemas.scene import load_scene
    default = load_scene("pinned2")[0]
    same = load_scene("pinned2", ["cloth.ks=5000", "simulation.simulation_steps=30"])[0]  # the file's values
    other = load_scene("pinned2", ["cloth.ks=5001"])[0]
    assert scene_hash(default, 10) == scene_hash(same, 10)
    assert scene_hash(default, 10) != scene_hash(other, 10)
    assert scene_hash(default, 10) != scene_hash(default, 11)


def test_presets_load_and_cover_the_writeup_studies():
    names = preset_names()
    for name in ("writeup-pinned-ks", "writeup-pinned-density", "writeup-sphere-ks", "writeup-selfcollision-ks",
                 "writeup-selfcollision-density", "writeup-sphere-bump-displacement"):
        assert name in names
    for name in names:
        s = build_sweep(name)
        variants = expand(s)
        name_variants(s, variants)
        assert variants and not [v.error for v in variants if v.error], name
    s = build_sweep("writeup-pinned-density")
    assert s.axes[0].values == [10, 150, 10000, 1000000] and s.axes[0].labels[0] == "1 g/cm²"
    bump = build_sweep("writeup-sphere-bump-displacement")
    bump_variants = expand(bump)
    name_variants(bump, bump_variants)
    assert len(bump_variants) == 4 and len({v.log_name for v in bump_variants}) == 1


def test_bad_preset_field_is_one_line(tmp_path):
    path = tmp_path / "mine.json"
    path.write_text(json.dumps({"scene": "pinned2", "vary": {"cloth.ks": [1, 2]}, "colour": "red"}))
    with pytest.raises(UserError, match="colour: unknown field"):
        build_sweep(str(path))
    path.write_text(json.dumps({"scene": "pinned2", "vary": [{"key": "cloth.ks", "values": [1, 2],
                                                              "labels": ["one"]}]}))
    with pytest.raises(UserError, match=r"vary\[0\]: labels"):
        build_sweep(str(path))


# --- running sweeps ------------------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def local_sweep(tmp_path_factory):
    out = tmp_path_factory.mktemp("local")
    code = sweep(out, *FOUR, "--workers", "2")
    return out, code


@pytest.mark.slow
@pytest.mark.gl
def test_local_sweep_writes_logs_tiles_table_and_sheet(local_sweep):
    out, code = local_sweep
    assert code == 0
    table = rows(out)
    assert [(r["ks"], r["density"], r["outcome"]) for r in table] == \
        [("500", "15", "complete"), ("500", "150", "complete"), ("5000", "15", "complete"),
         ("5000", "150", "complete")]
    from schemas.log import open_log
    for r in table:
        log = open_log(out / "logs" / r["log"])
        assert log.frame_count == 20 and log.run["status"] == "complete"
        assert float(log.scene["cloth"]["ks"]) == float(r["ks"])
        assert float(r["kinetic_energy"]) == pytest.approx(log.stats(19)["kinetic_energy"], rel=1e-5)
        assert float(r["sag_m"]) > 0.05  # the free corners have fallen
    # ten times the stiffness and ten times the mass move alike: the same shape, ten times the kinetic energy
    soft_light, stiff_heavy = table[0], table[3]
    assert float(stiff_heavy["max_strain"]) == pytest.approx(float(soft_light["max_strain"]), rel=1e-4)
    assert float(stiff_heavy["kinetic_energy"]) == pytest.approx(10 * float(soft_light["kinetic_energy"]), rel=1e-4)
    assert float(table[1]["max_strain"]) != pytest.approx(float(soft_light["max_strain"]), rel=1e-4)
    tiles = sorted((out / "tiles").glob("*.png"))
    assert len(tiles) == 4
    pixels = [np.asarray(Image.open(t).convert("RGB")) for t in tiles]
    assert all(p.shape == (72, 96, 3) for p in pixels)
    assert all((p != p[0, 0]).any(axis=2).mean() > 0.05 for p in pixels)  # the cloth is in the picture
    for drawn in ((p != p[0, 0]).any(axis=2) for p in pixels):  # framed (--fit): not cut off at an edge
        assert not (drawn[0].any() or drawn[-1].any() or drawn[:, 0].any() or drawn[:, -1].any())
    sheet = Image.open(out / "sheet.png")
    assert sheet.width > 2 * 96 and sheet.height > 2 * 72  # two by two, captions under the tiles


@pytest.mark.slow
@pytest.mark.gl
def test_cached_rerun_simulates_nothing(local_sweep, capsys):
    out, _ = local_sweep
    logs = {p: p.stat().st_mtime_ns for p in (out / "logs").glob("*.mcap")}
    before = read_csv(out / "results.csv", drop=())
    capsys.readouterr()
    assert sweep(out, *FOUR, "--workers", "2") == 0
    assert "0 simulated, 4 cached" in capsys.readouterr().out
    assert {p: p.stat().st_mtime_ns for p in (out / "logs").glob("*.mcap")} == logs
    after = read_csv(out / "results.csv", drop=())
    assert [{**r, "cached": ""} for r in after] == [{**r, "cached": ""} for r in before]  # wall times too
    assert {r["cached"] for r in after} == {"yes"}


@pytest.mark.slow
@pytest.mark.gl
def test_dask_cluster_gives_the_same_table(local_sweep, tmp_path):
    distributed = pytest.importorskip("distributed")
    local_out, _ = local_sweep
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None,
                                  host="127.0.0.1") as cluster:
        address = cluster.scheduler_address.replace("tcp://", "dask://")
        assert sweep(tmp_path, *FOUR, "--executor", address) == 0
        store = tmp_path / "store"  # a folder the workers share with this machine: logs are written there
        assert sweep(tmp_path / "stored", *FOUR, "--executor", address, "--store", str(store), "--no-render") == 0
    assert len(list(store.glob("*.mcap"))) == 4 and not (tmp_path / "stored" / "logs").exists()
    # the local table may come from the cached rerun: compare all but the wall times and that flag
    ignored = ("wall_s", "cached")
    dask_rows, local_rows = read_csv(tmp_path / "results.csv", ignored), read_csv(local_out / "results.csv", ignored)
    assert len(dask_rows) == 4 and dask_rows == local_rows
    assert sorted(p.name for p in (tmp_path / "logs").glob("*.mcap")) == \
        sorted(p.name for p in (local_out / "logs").glob("*.mcap"))  # the logs came back from the workers
    assert len(list((tmp_path / "tiles").glob("*.png"))) == 4


@pytest.mark.slow
def test_diverging_and_invalid_variants_do_not_stop_the_others(tmp_path):
    code = sweep(tmp_path, "pinned2", *SMALL, "--set", "simulation.simulation_steps=1",
                 "--vary", "cloth.ks=500,5e7,-1", "--frame", "19", "--workers", "2", "--no-render")
    assert code == 1  # a variant failed; the table is still written
    good, diverged, invalid = rows(tmp_path)
    assert good["outcome"] == "complete" and float(good["sag_m"]) > 0
    assert diverged["outcome"] == "diverged" and diverged["sag_m"] == "" and "diverged at frame" in diverged["reason"]
    assert int(diverged["frames_logged"]) < 20 and (tmp_path / "logs" / diverged["log"]).exists()
    assert invalid["outcome"] == "failed" and "cloth.ks" in invalid["reason"]
    assert not list((tmp_path / "logs").glob(".*.part*"))  # no side file left
    assert not (tmp_path / "sheet.png").exists()


@pytest.mark.slow
def test_ctrl_c_stops_the_sweep_and_keeps_finished_logs(tmp_path, repo):
    import signal
    import subprocess
    import sys
    import time
    command = [sys.executable, "-m", "pipeline", "sweep", "pinned2", *SMALL, "--set", "cloth.ks=500",
               "--vary", "simulation.simulation_steps=1,5000", "--frame", "299", "--workers", "2", "--no-render",
               "--out", str(tmp_path), "--quiet"]
    # SIGINT back to its default in the child: a pytest worker may carry an ignored SIGINT, which children
    # inherit (this test failed only in full runs, with exit 0: the sweep never saw the Ctrl-C)
    process = subprocess.Popen(command, cwd=repo, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                               preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    try:
        deadline = time.monotonic() + 60
        while not list((tmp_path / "logs").glob("*steps=1.mcap")) and time.monotonic() < deadline:
            time.sleep(0.2)  # the one-substep variant finishes first; the other runs on
        process.send_signal(signal.SIGINT)
        out, err = process.communicate(timeout=60)
    finally:
        if process.poll() is None:
            process.kill()
    assert process.returncode == 130, err
    quick, slow = rows(tmp_path)
    assert quick["outcome"] == "complete" and (tmp_path / "logs" / quick["log"]).exists()
    assert slow["outcome"] == "interrupted" and "Ctrl-C" in slow["reason"]
    assert "1 simulated" in out  # the stopped run wrote no log and is not counted
    logs = [p.name for p in (tmp_path / "logs").iterdir() if not p.name.startswith(".")]  # claims are hidden
    assert logs == [quick["log"]]  # no partial log left behind


def test_a_key_no_variant_accepts_is_one_line_and_writes_nothing(tmp_path, capsys):
    assert main(["sweep", "pinned2", "--vary", "cloth.kz=1,2", "--out", str(tmp_path / "out"), "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "every variant is invalid" in err[0] and "'kz' was unexpected" in err[0]
    assert not (tmp_path / "out").exists()


def test_unreachable_scheduler_is_a_one_line_error(tmp_path, capsys):
    code = sweep(tmp_path, *FOUR, "--executor", "dask://127.0.0.1:9", "--no-render")
    assert code == 1
    assert "cannot reach the Dask scheduler" in capsys.readouterr().err


def test_bad_input_is_refused_before_anything_runs(tmp_path, capsys):
    assert sweep(tmp_path, "nosuch", "--vary", "cloth.ks=1,2") == 2
    assert sweep(tmp_path, "pinned2", "--vary", "render.shader=bump,glitter") == 2
    assert sweep(tmp_path, "pinned2", "--vary", "cloth.ks=1,2", "--frame", "5", "--frames", "3") == 2
    assert sweep(tmp_path, "pinned2", "--vary", "cloth.ks=1,2", "--workers", "0") == 2
    err = capsys.readouterr().err
    assert "nosuch: no such scene" in err and "unknown shader 'glitter'" in err and "--frames" in err
    assert "--workers: must be at least 1, got 0" in err
    assert not list(tmp_path.rglob("*.mcap"))


@pytest.mark.slow
def test_two_sweeps_into_one_folder_share_their_logs(tmp_path, repo):
    """Started together with the same arguments: neither fails, each log is simulated once and both tables
    agree (which run found a log cached depends on timing, so that column is left out)."""
    import subprocess
    import sys
    command = [sys.executable, "-m", "pipeline", "sweep", *FOUR, "--workers", "1", "--out", str(tmp_path), "--quiet"]
    runs = [subprocess.Popen(command, cwd=repo, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
            for _ in range(2)]
    outputs = [run.communicate(timeout=300) for run in runs]
    assert [run.returncode for run in runs] == [0, 0], [err for _, err in outputs]
    simulated = sum(int(out.split(" simulated")[0].rsplit(" ", 1)[-1]) for out, _ in outputs)
    assert simulated == 4  # four variants, four distinct logs, each written by one of the two
    table = read_csv(tmp_path / "results.csv", drop=("wall_s", "cached"))
    assert [row["outcome"] for row in table] == ["complete"] * 4
    logs = sorted(p.name for p in (tmp_path / "logs").iterdir() if not p.name.startswith("."))
    assert logs == sorted(row["log"] for row in table)
