"""The reader checks what it reads: a log that breaks the contract is one line naming the topic, the frame and
the field (exit 2 from every command that reads logs), never a wrong picture or a traceback."""
from __future__ import annotations

import numpy as np
import pytest

from schemas.log import LogContentError, LogWriter, open_log

SIZE, FRAMES = 4, 6
STATS = dict.fromkeys(["substeps", "wall_time", "kinetic_energy", "max_strain", "constraint_corrections",
                       "object_contacts", "self_contacts"], 0)


def _grid_triangles(n: int) -> np.ndarray:
    tris = []
    for y in range(n - 1):
        for x in range(n - 1):
            a = y * n + x
            tris += [(a, a + n, a + 1), (a + 1, a + n, a + n + 1)]
    return np.array(tris, dtype=np.uint32)


def write_log(path, scene, *, triangles=None, uvs=None, order=None, frame_edit=None, stats_edit=None):
    """A 4x4 cloth, 6 frames; `order` the frame numbers in the order written, `frame_edit(i, pos, nrm, t)`
    returns what frame i really gets."""
    n = SIZE * SIZE
    triangles = _grid_triangles(SIZE) if triangles is None else triangles
    grid = np.stack(np.meshgrid(np.linspace(0, 1, SIZE), np.linspace(0, 1, SIZE)), -1).reshape(-1, 2)
    uvs = grid.astype(np.float32) if uvs is None else uvs
    with open(path, "wb") as f, LogWriter(f) as writer:
        writer.write_header(scene, {"integrator": "verlet"}, "test", {}, SIZE, SIZE, triangles, uvs, [0, SIZE - 1])
        for i in order or range(FRAMES):
            positions = np.column_stack([grid[:, 0], np.full(n, 1.0 - 0.01 * i), grid[:, 1]])
            normals = np.tile([0.0, 1.0, 0.0], (n, 1))
            t = i / 90
            if frame_edit is not None:
                positions, normals, t = frame_edit(i, positions, normals, t)
            writer.write_frame(i, t, positions, normals, STATS if stats_edit is None else stats_edit(i, dict(STATS)))
    return path


def _nan_normal(i, p, n, t):
    if i == 2:
        n = n.copy()
        n[5, 1] = np.nan
    return p, n, t


def _short_positions(i, p, n, t):
    return (p[:-1], n, t) if i == 3 else (p, n, t)


def _late_clock(i, p, n, t):
    return p, n, (1.0 if i == 4 else t)


def _bad_vertex():
    tris = _grid_triangles(SIZE)
    tris[5, 1] = 999999
    return tris


CASES = {  # name -> (write_log options, what the one line says)
    "vertex-999999": (lambda: {"triangles": _bad_vertex()},
                      "/cloth/topology: triangles names vertex 999999 of a 16-vertex cloth (triangle 5)"),
    "short-uvs": (lambda: {"uvs": np.zeros((SIZE * SIZE - 1, 2), np.float32)},
                  "/cloth/topology: uvs holds 30 values, expected vertices 16 x 2 = 32"),
    "wrong-length": (lambda: {"frame_edit": _short_positions},
                     "/cloth/frame frame 3: positions holds 45 values, expected vertices 16 x 3 = 48"),
    "nan": (lambda: {"frame_edit": _nan_normal}, "/cloth/frame frame 2: normals holds NaN or infinity (row 5"),
    "out-of-order": (lambda: {"order": [0, 1, 3, 2, 4, 5]},
                     "/cloth/frame frame 2: log_time comes after frame 3 in the file"),
    "wrong-clock": (lambda: {"frame_edit": _late_clock}, "/cloth/frame frame 4: sim_time is 1.0, not frame / fps"),
}


@pytest.fixture
def scene(make_scene):
    return make_scene(cloth={"num_width_points": SIZE, "num_height_points": SIZE})


def test_a_well_formed_log_passes_every_check(tmp_path, scene):
    log = open_log(write_log(tmp_path / "ok.mcap", scene))
    assert log.verify() == [] and [f.frame for f in log.frames()] == list(range(FRAMES))


@pytest.mark.parametrize("case", sorted(CASES))
def test_the_reader_names_topic_frame_and_field(case, tmp_path, scene):
    options, said = CASES[case]
    path = write_log(tmp_path / f"{case}.mcap", scene, **options())
    with pytest.raises(LogContentError) as caught:
        log = open_log(path)
        log.verify()
    message = str(caught.value)
    assert message.startswith(f"{path}: ") and said in message and "\n" not in message, message


def test_per_frame_checks_fire_on_the_frame_read_too(tmp_path, scene):
    log = open_log(write_log(tmp_path / "nan.mcap", scene, frame_edit=_nan_normal))
    log.frame(1)  # the frames before it read as usual
    with pytest.raises(LogContentError, match="frame 2: normals"):
        log.frame(2)


@pytest.mark.parametrize("value", [np.inf, -np.inf, np.nan])
def test_any_non_finite_value_is_found(value):
    from schemas.log.checks import frame_arrays
    from schemas.messages import WIRE
    positions = np.ones((16, 3), np.float32)
    positions[7, 2] = value
    msg = WIRE["ClothFrame"](frame=1, sim_time=1 / 90, positions=positions.tobytes(), normals=positions.tobytes())
    with pytest.raises(LogContentError, match=r"frame 1: positions holds NaN or infinity \(row 7: "):
        frame_arrays("x.mcap", 1, msg, 16, 90.0)


def test_huge_finite_values_are_finite():
    """The check sums in float64, which float32 values cannot overflow."""
    from schemas.log.checks import frame_arrays
    from schemas.messages import WIRE
    big = np.full((16, 3), np.finfo(np.float32).max, np.float32)
    msg = WIRE["ClothFrame"](frame=1, sim_time=1 / 90, positions=big.tobytes(), normals=(-big).tobytes())
    assert np.array_equal(frame_arrays("x.mcap", 1, msg, 16, 90.0)[0], big)


def test_the_grid_must_match_the_scene(tmp_path, make_scene):
    other = make_scene(cloth={"num_width_points": 5, "num_height_points": SIZE})
    with pytest.raises(LogContentError, match="/cloth/topology: num_width_points is 4, but /scene's cloth has 5"):
        open_log(write_log(tmp_path / "grid.mcap", other))


def _nan_energy(i, stats):
    return {**stats, "kinetic_energy": float("nan")} if i == 3 else stats


def test_stats_are_checked_too(tmp_path, scene, run_cli):
    path = write_log(tmp_path / "stats.mcap", scene, stats_edit=_nan_energy)
    with pytest.raises(LogContentError, match="/solver/stats frame 3: kinetic_energy is nan"):
        open_log(path).stats(3)
    result = run_cli("export", str(path), "--format", "foxglove", "--out", str(tmp_path / "fg.mcap"), "--quiet")
    assert result.returncode == 2 and result.stderr.count("\n") == 1, result.stderr
    assert "/solver/stats frame 3: kinetic_energy is nan" in result.stderr and not (tmp_path / "fg.mcap").exists()


COMMANDS = {
    "info": lambda log, out: ["info", str(log)],
    "replay": lambda log, out: ["replay", str(log), "--save", str(out / "x.rrd"), "--quiet"],
    "render": lambda log, out: ["render", str(log), "--shader", "normal", "--size", "32x24", "--out", str(out),
                                "--quiet"],
    "export": lambda log, out: ["export", str(log), "--format", "ply", "--out", str(out / "ply"), "--quiet"],
}


@pytest.mark.parametrize("command", sorted(COMMANDS))
@pytest.mark.parametrize("case", ["vertex-999999", "nan"])
def test_every_command_stops_with_one_line(command, case, tmp_path, scene, run_cli):
    options, said = CASES[case]
    path = write_log(tmp_path / f"{case}.mcap", scene, **options())
    result = run_cli(*COMMANDS[command](path, tmp_path), timeout=120)
    assert result.returncode == 2, result.stdout + result.stderr
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"clothsim {command}: error: {path}: ") and said in lines[0], lines
    assert not (tmp_path / "ply").exists() and not (tmp_path / "x.rrd").exists()
