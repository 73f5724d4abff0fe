"""`clothsim replay`: the .rrd it writes is read back with rerun-sdk's own reader and compared with the log."""
from __future__ import annotations

import contextlib
import io
import json
import re
import shutil
import socket
from pathlib import Path

import numpy as np
import pyarrow as pa
import pytest
from mcap.reader import make_reader
from rerun.chunk import RrdReader

from pipeline.cli.main import main
from pipeline.errors import UserError
from pipeline.stages.rerun_viewer import DEFAULT_VIEWER_PORT, viewer_url
from pipeline.stages.rerun_entities import CLOTH, PINNED, PLANES, SCENE_DOCUMENT, SPHERES, STAT_SERIES, WORLD
from schemas.log import TOPIC_FRAME, open_log

BASE_ENTITIES = {WORLD, CLOTH, SCENE_DOCUMENT, *STAT_SERIES.values()}
GOLDEN = Path(__file__).resolve().parents[1] / "golden"


def golden_path(name: str) -> Path:
    return GOLDEN / f"{name}.mcap"


def replay(*argv):
    """Run the CLI in-process; (exit code, stdout, stderr)."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main(["replay", *map(str, argv), "--quiet"])
    return code, out.getvalue(), err.getvalue()


class Recording:
    """The chunks of an .rrd, as rerun's reader gives them back."""

    def __init__(self, path):
        self.reader = RrdReader(path)
        self.chunks = [(c.entity_path, c.is_static, c.timeline_names, c.to_record_batch())
                       for c in self.reader.stream()]

    @property
    def entities(self) -> set:
        return {entity for entity, *_ in self.chunks if not entity.startswith("/__")}

    def static(self, entity: str) -> dict:
        """component -> its static value: the last one logged, as rerun keeps it (a follow logs the scene text
        again once the log is finalised, and rerun may put both rows in one chunk)"""
        found = {}
        for e, static, _, batch in self.chunks:
            if e == entity and static:
                found.update({name: batch.column(name)[batch.num_rows - 1] for name in batch.schema.names
                              if ":" in name})
        return found

    def temporal(self, entity: str, component: str):
        """(frame numbers, sim_time ns, rows as numpy arrays), in frame order."""
        frames, times, rows = [], [], []
        for e, static, _, batch in self.chunks:
            if e == entity and not static and component in batch.schema.names:
                frames += batch.column("frame").to_pylist()
                times += batch.column("sim_time").cast(pa.int64()).to_pylist()
                rows += [_numpy(value) for value in batch.column(component)]
        order = np.argsort(frames, kind="stable")
        return [frames[i] for i in order], [times[i] for i in order], [rows[i] for i in order]


def _numpy(value) -> np.ndarray:
    values = value.values
    while pa.types.is_fixed_size_list(values.type) or pa.types.is_list(values.type):
        values = values.flatten()
    return values.to_numpy(zero_copy_only=False)


@pytest.fixture(scope="module")
def replayed(tmp_path_factory):
    """Golden scene name -> (its log, the Recording of its default replay, stdout); each replayed once."""
    cache = {}

    def get(name):
        if name not in cache:
            folder = tmp_path_factory.mktemp(name)
            log_path = folder / f"{name}.mcap"
            shutil.copy(golden_path(name), log_path)
            code, out, err = replay(log_path)
            assert code == 0, err
            cache[name] = (open_log(log_path), Recording(folder / f"{name}.rrd"), out)
        return cache[name]
    return get


@pytest.fixture(scope="module")
def chunked_log(tmp_path_factory, rechunked_copy):
    """pinned2's golden log rewritten with small chunks, so that cutting or damaging it loses only some frames."""
    path = rechunked_copy(golden_path("pinned2"), tmp_path_factory.mktemp("chunked") / "chunked.mcap", 16384)
    with open(path, "rb") as f:
        summary = make_reader(f).get_summary()
    frame_channel = next(cid for cid, channel in summary.channels.items() if channel.topic == TOPIC_FRAME)
    frame_chunks = [c for c in summary.chunk_indexes if frame_channel in c.message_index_offsets]
    assert len(frame_chunks) > 5
    return path, frame_chunks


def test_default_rrd_lands_next_to_the_log_with_a_one_line_summary(replayed):
    log, recording, out = replayed("pinned2")
    rrd = log.path.with_suffix(".rrd")
    assert rrd.is_file() and rrd.stat().st_size > 0
    assert sorted(p.name for p in log.path.parent.iterdir()) == ["pinned2.mcap", "pinned2.rrd"]  # no temp left
    assert out.count("\n") == 1
    assert re.search(rf"{re.escape(str(rrd))} \([\d.]+ MB\): 75 frames replayed \(frames 0..74\) in [\d.]+ s "
                     rf"\(\d+ frames/s\)", out)


@pytest.mark.parametrize("name, extra", [("pinned2", {PINNED}), ("sphere", {SPHERES}), ("plane", {PLANES})])
def test_entity_paths(replayed, name, extra):
    log, recording, _ = replayed(name)
    assert recording.entities == BASE_ENTITIES | extra


def test_every_frame_is_on_both_timelines_and_nothing_else(replayed):
    log, recording, _ = replayed("pinned2")
    for entity in [CLOTH, PINNED, *STAT_SERIES.values()]:
        component = {CLOTH: "Mesh3D:vertex_positions", PINNED: "Points3D:positions"}.get(entity, "Scalars:scalars")
        frames, times, _ = recording.temporal(entity, component)
        assert frames == list(range(log.frame_count)) == list(range(75)), entity
        assert times == log.frame_times, entity
    timelines = {name for *_, names, _ in recording.chunks for name in names}
    assert timelines == {"frame", "sim_time"}  # no wall-clock log_time, no log_tick


@pytest.mark.parametrize("index", [0, 37, 74])
def test_a_chosen_frame_has_the_logs_positions_and_normals(replayed, index):
    log, recording, _ = replayed("sphere")
    frame = log.frame(index)
    _, _, positions = recording.temporal(CLOTH, "Mesh3D:vertex_positions")
    _, _, normals = recording.temporal(CLOTH, "Mesh3D:vertex_normals")
    np.testing.assert_array_equal(positions[index].reshape(-1, 3), frame.positions)
    np.testing.assert_array_equal(normals[index].reshape(-1, 3), frame.normals)


def test_static_topology_does_not_shadow_the_moving_cloth(replayed):
    log, recording, _ = replayed("pinned2")
    static = recording.static(CLOTH)
    np.testing.assert_array_equal(_numpy(static["Mesh3D:triangle_indices"]).reshape(-1, 3), log.topology.triangles)
    np.testing.assert_array_equal(_numpy(static["Mesh3D:vertex_texcoords"]).reshape(-1, 2), log.topology.uvs)
    for entity, is_static, _, batch in recording.chunks:
        if is_static:
            assert not {"Mesh3D:vertex_positions", "Mesh3D:vertex_normals", "Points3D:positions"} & set(
                batch.schema.names), entity
    _, _, positions = recording.temporal(CLOTH, "Mesh3D:vertex_positions")
    assert np.abs(positions[-1] - positions[0]).max() > 0.05  # the cloth falls: the timeline is not frozen


def test_scalars_match_solver_stats(replayed):
    log, recording, _ = replayed("sphere")
    stats = list(log.iter_stats())
    assert any(s["object_contacts"] > 0 for s in stats)  # the plot has something to show
    for field, entity in STAT_SERIES.items():
        _, _, values = recording.temporal(entity, "Scalars:scalars")
        np.testing.assert_array_equal(np.concatenate(values), [float(s[field]) for s in stats], err_msg=field)


def test_pinned_points_follow_the_pinned_vertices(replayed):
    log, recording, _ = replayed("pinned2")
    assert len(log.topology.pinned) == 2
    _, _, points = recording.temporal(PINNED, "Points3D:positions")
    for index in (0, 74):
        np.testing.assert_array_equal(points[index].reshape(-1, 3), log.frame(index).positions[log.topology.pinned])


def test_colliders_come_from_the_scene(replayed):
    log, recording, _ = replayed("sphere")
    sphere = log.scene["sphere"][0]
    static = recording.static(SPHERES)
    np.testing.assert_allclose(_numpy(static["Ellipsoids3D:centers"]), sphere["origin"])
    drawn = _numpy(static["Ellipsoids3D:half_sizes"])  # a little inside, so the cloth on it covers it whole
    assert np.all(drawn == drawn[0]) and 0.95 * sphere["radius"] < drawn[0] < sphere["radius"]

    log, recording, _ = replayed("plane")
    plane = log.scene["plane"][0]
    static = recording.static(PLANES)
    vertices = _numpy(static["Mesh3D:vertex_positions"]).reshape(-1, 3)
    normals = _numpy(static["Mesh3D:vertex_normals"]).reshape(-1, 3)
    np.testing.assert_allclose(normals, [plane["normal"]] * 4, atol=1e-6)
    below = (vertices - plane["point"]) @ np.asarray(plane["normal"])  # drawn just under the cloth lying on it
    assert np.allclose(below, below[0], atol=1e-6) and -0.01 < below[0] < -0.001
    a, b, c = vertices[_numpy(static["Mesh3D:triangle_indices"])[:3]]
    assert np.dot(np.cross(b - a, c - a), plane["normal"]) > 0  # the lit side faces the cloth


def test_blueprint_and_scene_document_are_in_the_recording(replayed):
    log, recording, _ = replayed("sphere")
    assert len(recording.reader.blueprints()) == 1
    text = recording.static(SCENE_DOCUMENT)["TextDocument:text"].as_py()[0]
    scene_json = re.search(r"## Scene\n```json\n(.*?)\n```", text, re.S).group(1)
    assert json.loads(scene_json) == log.scene
    assert "verlet" in text and log.path.name in text


def test_frame_range_saved_elsewhere(tmp_path):
    target = tmp_path / "new" / "dir" / "part.rrd"
    code, out, err = replay(golden_path("pinned4"), "--frames", "10:20", "--save", target)
    assert code == 0, err
    assert "10 frames replayed (frames 10..19)" in out
    log, recording = open_log(golden_path("pinned4")), Recording(target)
    frames, times, positions = recording.temporal(CLOTH, "Mesh3D:vertex_positions")
    assert frames == list(range(10, 20))
    assert times == log.frame_times[10:20]
    np.testing.assert_array_equal(positions[5].reshape(-1, 3), log.frame(15).positions)
    assert sorted(p.name for p in target.parent.iterdir()) == ["part.rrd"]


@pytest.mark.parametrize("spec, expected", [("5:60:10", [5, 15, 25, 35, 45, 55]), ("-1", [74]),
                                            ("70:", [70, 71, 72, 73, 74]), (":2", [0, 1])])
def test_frame_selections(tmp_path, spec, expected):
    code, _, err = replay(golden_path("plane"), f"--frames={spec}", "--save", tmp_path / "x.rrd")
    assert code == 0, err
    frames, _, _ = Recording(tmp_path / "x.rrd").temporal(CLOTH, "Mesh3D:vertex_positions")
    assert frames == expected


@pytest.mark.parametrize("spec", ["abc", "80:", "1:2:0", "3-5"])
def test_a_bad_frame_range_is_a_one_line_error(tmp_path, spec):
    code, out, err = replay(golden_path("plane"), f"--frames={spec}", "--save", tmp_path / "x.rrd")
    assert code == 2 and out == ""
    assert err.count("\n") == 1 and err.startswith("clothsim replay: error: --frames") and "Traceback" not in err
    assert list(tmp_path.iterdir()) == []


def test_unreadable_inputs_are_one_line_errors(tmp_path):
    code, _, err = replay(tmp_path / "missing.mcap")
    assert code == 2 and err == f"clothsim replay: error: {tmp_path / 'missing.mcap'}: no such log file\n"
    text = tmp_path / "notes.mcap"
    text.write_text("not a log at all\n")
    code, _, err = replay(text)
    assert code == 2 and err.count("\n") == 1 and "not an MCAP file" in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["notes.mcap"]


def test_save_never_overwrites_the_log(tmp_path):
    log_path = tmp_path / "plane.mcap"
    shutil.copy(golden_path("plane"), log_path)
    code, _, err = replay(log_path, "--save", log_path)
    assert code == 2 and "is the log being replayed" in err
    assert log_path.read_bytes() == golden_path("plane").read_bytes()


def test_a_truncated_log_replays_its_readable_frames_and_says_so(tmp_path, chunked_log):
    path, frame_chunks = chunked_log
    data = path.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[:len(data) * 6 // 10])
    code, out, err = replay(cut)
    assert code == 0, err
    assert "recovered by scanning" in err and "truncated record" in err
    assert out.endswith(", from a recovered log\n")
    replayed_count = int(re.search(r"(\d+) frames replayed", out).group(1))
    assert 5 < replayed_count < 75
    recovered, original = open_log(cut), open_log(path)
    frames, _, positions = Recording(tmp_path / "cut.rrd").temporal(CLOTH, "Mesh3D:vertex_positions")
    assert frames == list(range(replayed_count)) and replayed_count >= recovered.frame_count - 1
    np.testing.assert_array_equal(positions[-1].reshape(-1, 3), original.frame(replayed_count - 1).positions)


def test_a_log_cut_before_its_first_frame_is_a_clear_error(tmp_path, chunked_log):
    path, frame_chunks = chunked_log
    cut = tmp_path / "header_only.mcap"
    cut.write_bytes(path.read_bytes()[:frame_chunks[0].chunk_start_offset])
    code, out, err = replay(cut)
    assert code == 2 and out == ""
    assert err.splitlines()[-1] == f"clothsim replay: error: {cut}: no readable frames (the log was recovered, " \
                                   f"see the warnings above)"
    assert not cut.with_suffix(".rrd").exists()


def test_flipped_bytes_skip_the_damaged_frames_and_fail(tmp_path, chunked_log):
    path, frame_chunks = chunked_log
    damaged = bytearray(path.read_bytes())
    chunk = frame_chunks[len(frame_chunks) // 2]
    middle = chunk.chunk_start_offset + chunk.chunk_length // 2
    damaged[middle:middle + 32] = bytes(b ^ 0xFF for b in damaged[middle:middle + 32])
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(bytes(damaged))
    code, out, err = replay(bad)
    assert code == 1
    warning = err.strip()
    assert warning.count("\n") == 0 and "unreadable, skipped" in warning and "CRCValidationError" in warning
    skipped = int(re.search(r", (\d+) skipped", out).group(1))
    original = open_log(path)
    frames, _, positions = Recording(tmp_path / "bad.rrd").temporal(CLOTH, "Mesh3D:vertex_positions")
    assert 0 < skipped < 20 and len(frames) == 75 - skipped and frames[-1] == 74
    for frame, value in zip(frames, positions):  # every frame that made it is the log's, none is garbage
        np.testing.assert_array_equal(value.reshape(-1, 3), original.frame(frame).positions)


def test_connecting_to_no_viewer_is_a_one_line_error(tmp_path):
    with socket.socket() as probe:
        if probe.connect_ex(("127.0.0.1", DEFAULT_VIEWER_PORT)) == 0:
            pytest.skip("a rerun viewer is running on the default port")
    log_path = tmp_path / "plane.mcap"
    shutil.copy(golden_path("plane"), log_path)
    code, out, err = replay(log_path, "--connect")
    assert code == 1 and out == ""
    assert err.count("\n") == 1 and "no rerun viewer is listening" in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["plane.mcap"]


def test_viewer_addresses():
    assert viewer_url("9000") == "rerun+http://127.0.0.1:9000/proxy"
    assert viewer_url("192.168.1.2:9876") == "rerun+http://192.168.1.2:9876/proxy"
    assert viewer_url("rerun+https://example.org:443/proxy") == "rerun+https://example.org:443/proxy"
    with pytest.raises(UserError):
        viewer_url("no such thing")
