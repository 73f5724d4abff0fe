"""`clothsim compare A B`: exit 0 within the tolerance, 1 beyond it naming the first frame and vertex, 2 when the
logs cannot be compared (one line, no traceback); what differs in the scene and the stats; the chart, the JSON
and the rerun recording."""
from __future__ import annotations

import contextlib
import io
import json

import numpy as np
import pytest

from pipeline.cli.main import main
from pipeline.stages.compare import compare_logs, differences, flatten
from pipeline.stages.simulate import run_to_log
from schemas.log import LogWriter, open_log
from tests.make_golden import reduced_overrides

PNG = b"\x89PNG\r\n\x1a\n"


def write_run(path, scene, frames: int):
    with open(path, "wb") as stream:
        run_to_log(scene, "scenes/pinned2.json", frames, LogWriter(stream))
    return path


@pytest.fixture(scope="module")
def logs(tmp_path_factory, golden_dir, reference_scene):
    """The golden pinned2, the same run 1 % stiffer, and pinned2 at its own 50x50 for 3 frames."""
    folder = tmp_path_factory.mktemp("compare")
    golden = golden_dir / "pinned2.mcap"
    stiff = write_run(folder / "stiff.mcap", reference_scene("pinned2", *reduced_overrides("pinned2"),
                                                             "cloth.ks=5050"), 75)
    big = write_run(folder / "big.mcap", reference_scene("pinned2"), 3)
    return {"golden": golden, "stiff": stiff, "big": big, "folder": folder}


def compare(*argv):
    """The command in this process: (exit code, stdout, stderr)."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main(["compare", *map(str, argv), "--quiet"])
    return code, out.getvalue(), err.getvalue()


def test_a_log_compared_with_itself_exits_0(run_cli, logs):
    done = run_cli("compare", str(logs["golden"]), str(logs["golden"]))
    assert done.returncode == 0, done.stderr
    lines = done.stdout.splitlines()
    assert lines[-1].startswith("OK: every compared frame (frames 0..74) is within 1e-05 m")
    assert "scene     same" in lines and "stats     the same in every frame" in lines
    assert "frames    every vertex of the 75 compared frames is where it is in A (0 m)" in lines
    assert _frame_rows(lines) == []  # no table of zeros
    every = run_cli("compare", str(logs["golden"]), str(logs["golden"]), "--all-frames")
    assert [row[0] for row in _frame_rows(every.stdout.splitlines())] == list(range(75))  # unless asked


def _frame_rows(lines):
    """(frame, max) of the frame table's rows."""
    rows = [line.split() for line in lines]
    return [(int(row[0]), float(row[2])) for row in rows if row[:1] and row[0].isdigit()]


def test_a_one_percent_stiffer_run_exits_1_naming_the_first_frame_beyond(run_cli, logs):
    done = run_cli("compare", str(logs["golden"]), str(logs["stiff"]))
    assert done.returncode == 1, done.stderr
    a, b = open_log(logs["golden"]), open_log(logs["stiff"])
    error = [np.linalg.norm(fa.positions.astype(float) - fb.positions, axis=1) for fa, fb in zip(a.frames(), b.frames())]
    first = next(i for i, e in enumerate(error) if e.max() > 1e-5)  # counted here, independently
    vertex = int(error[first].argmax())
    last = done.stdout.splitlines()[-1]
    assert last.startswith(f"DIFFERENT: frame {first}, vertex {vertex} (x={vertex % 16}, y={vertex // 16}) is ")
    assert "scene     1 key differs: cloth.ks 5000.0 -> 5050" in done.stdout  # why they differ
    assert "kinetic_energy" in done.stdout and "beyond" in done.stdout
    rows = _frame_rows(done.stdout.splitlines())  # 20 of the 75: the first, the last, the first beyond, the worst
    assert len(rows) == 20 and {0, 74, first} <= {frame for frame, _ in rows}
    assert max(largest for _, largest in rows) == pytest.approx(max(e.max() for e in error), rel=1e-2)
    assert [frame for frame, _ in rows] == sorted(frame for frame, _ in rows)


def test_logs_of_different_grids_exit_2_with_one_line(run_cli, logs):
    done = run_cli("compare", str(logs["golden"]), str(logs["big"]))
    assert done.returncode == 2 and done.stdout == ""
    assert done.stderr.count("\n") == 1 and "Traceback" not in done.stderr
    assert "16x16" in done.stderr and "50x50" in done.stderr and "different grids" in done.stderr


def test_foreign_and_missing_files_exit_2_with_one_line(logs):
    text = logs["folder"] / "notes.mcap"
    text.write_text("not a log\n")
    for other in (text, logs["folder"] / "missing.mcap"):
        code, out, err = compare(logs["golden"], other)
        assert code == 2 and out == "" and err.count("\n") == 1 and str(other) in err


def test_a_damaged_frame_exits_2_naming_it(tmp_path, logs, rechunked_copy):
    path = rechunked_copy(logs["golden"], tmp_path / "damaged.mcap")
    chunks = open_log(path)._chunks
    data = bytearray(path.read_bytes())
    middle = (chunks[-2].offset + chunks[-1].offset) // 2
    data[middle:middle + 64] = b"\xff" * 64
    path.write_bytes(bytes(data))
    code, out, err = compare(logs["golden"], path)
    assert code == 2 and out == ""
    assert err.count("\n") == 1 and "cannot compare" in err and "frame" in err and "damaged.mcap" in err


def test_no_common_frame_or_another_clock_exits_2(tmp_path, logs, reference_scene):
    empty = tmp_path / "empty.mcap"
    source = open_log(logs["golden"])
    topo = source.topology
    with open(empty, "wb") as stream, LogWriter(stream) as writer:
        writer.write_header(source.scene, source.solver, source.source, source.versions, topo.num_width_points,
                            topo.num_height_points, topo.triangles, topo.uvs, topo.pinned)
    code, _, err = compare(logs["golden"], empty)
    assert code == 2 and "holds no frames" in err and err.count("\n") == 1
    slow = write_run(tmp_path / "slow.mcap", reference_scene("pinned2", *reduced_overrides("pinned2"),
                                                             "simulation.frames_per_sec=60"), 3)
    code, _, err = compare(logs["golden"], slow)
    assert code == 2 and "frame 1 is at sim_time" in err and "different frame rates" in err


def test_frames_and_tolerance_choose_what_counts(logs):
    first = compare_logs(open_log(logs["golden"]), open_log(logs["stiff"])).first_beyond.frame
    code, out, _ = compare(logs["golden"], logs["stiff"], "--frames", f"0:{first}")
    assert code == 0 and f"(frames 0..{first - 1})" in out.splitlines()[-1]
    assert compare(logs["golden"], logs["stiff"], "--tolerance", "0.01")[0] == 0
    code, _, err = compare(logs["golden"], logs["stiff"], "--tolerance", "-1")
    assert code == 2 and "--tolerance" in err
    code, _, err = compare(logs["golden"], logs["stiff"], "--frames", "80:")
    assert code == 2 and "--frames" in err


def test_plot_json_and_rrd(tmp_path, logs):
    plot, rrd = tmp_path / "charts" / "d.png", tmp_path / "d.rrd"
    code, out, _ = compare(logs["golden"], logs["stiff"], "--plot", plot, "--rrd", rrd, "--json")
    assert code == 1
    assert plot.read_bytes().startswith(PNG) and plot.stat().st_size > 10_000
    d = json.loads(out)
    assert d["within"] is False and len(d["frames"]) == 75 and d["first_beyond"]["frame"] > 0
    assert {"key": "cloth.ks", "a": 5000.0, "b": 5050} in d["scene_differences"]
    from rerun.chunk import RrdReader
    colored = [c for c in RrdReader(rrd).stream() if c.entity_path == "/world/cloth" and not c.is_static
               and "Mesh3D:vertex_colors" in c.to_record_batch().schema.names]
    assert sum(c.to_record_batch().num_rows for c in colored) == 75  # B's every frame, coloured
    assert sorted(p.name for p in tmp_path.iterdir()) == ["charts", "d.rrd"]  # no temporary left


def test_scene_differences_name_key_paths():
    a = {"cloth": {"ks": 5000, "pinned": [[0, 0]]}, "sphere": [{"radius": 0.2}], "plane": []}
    b = {"cloth": {"ks": 5000, "pinned": [[0, 1]]}, "sphere": [{"radius": 0.3}], "plane": [], "new": 1}
    assert flatten(a)["sphere[0].radius"] == 0.2
    assert differences(a, b) == [("cloth.pinned", [[0, 0]], [[0, 1]]), ("new", None, 1),
                                 ("sphere[0].radius", 0.2, 0.3)]
