"""The log's writer and reader: self-describing MCAP, read by the index, damage read as far as it goes.

The fault runs of `clothsim simulate` (Ctrl-C, SIGKILL, full disk, ...) are in tests/pipeline/."""
from __future__ import annotations

import tracemalloc

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap.writer import Writer
from mcap_protobuf.decoder import DecoderFactory

from schemas.log import TOPIC_FRAME, LogError, LogWriter, frame_time_ns, open_log
from sim import Simulator, build_model

SMALL = ["cloth.num_width_points=12", "cloth.num_height_points=12", "cloth.pinned=[[0, 0], [11, 0]]"]

# the tests share one log; run_cli is function-scoped, so the module keeps it here
pytestmark = pytest.mark.xdist_group("schemas_log")


@pytest.fixture(scope="module")
def _small_logs():
    return {}


@pytest.fixture
def small_log(_small_logs, tmp_path_factory, run_cli):
    """pinned2 at 12x12, 40 frames, as `clothsim simulate` writes it; made once per module (and worker)."""
    if "path" not in _small_logs:
        path = tmp_path_factory.mktemp("log") / "pinned2.mcap"
        set_args = [arg for override in SMALL for arg in ("--set", override)]
        result = run_cli("simulate", "pinned2", "--frames", "40", "--out", str(path), "--quiet", *set_args)
        assert result.returncode == 0, result.stderr
        _small_logs["path"] = path
    return _small_logs["path"]


def test_a_closed_log_is_finalised_and_complete(small_log):
    log = open_log(small_log)
    assert log.finalised and not log.recovered and log.frame_count == 40
    assert log.run["status"] == "complete"


def test_the_log_holds_the_scene_with_its_defaults(small_log, reference_scene):
    assert open_log(small_log).scene == reference_scene("pinned2", *SMALL)


def test_frames_equal_the_solver_state(small_log, reference_scene):
    log = open_log(small_log)
    for frame, logged in zip(Simulator(build_model(reference_scene("pinned2", *SMALL))).frames(40), log.frames()):
        assert logged.frame == frame.index and logged.sim_time == frame.sim_time
        assert np.array_equal(logged.positions, frame.positions.astype(np.float32))
        assert np.array_equal(logged.normals, frame.normals.astype(np.float32))


def test_normals_are_unit_length(small_log):
    assert np.allclose(np.linalg.norm(open_log(small_log).frame(39).normals, axis=1), 1.0, atol=1e-6)


def test_topology_is_the_grid(small_log):
    topology = open_log(small_log).topology
    assert topology.triangles.shape == (2 * 11 * 11, 3) and topology.uvs.shape == (144, 2)
    assert sorted(topology.pinned.tolist()) == [0, 11]


def _decoded_frames(path):
    """(log_time, publish_time, decoded ClothFrame) of every frame, by mcap-protobuf-support alone."""
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        return [(m.log_time, m.publish_time, d) for _, _, m, d in reader.iter_decoded_messages(topics=[TOPIC_FRAME])]


def test_any_mcap_tool_decodes_it_from_the_embedded_schemas(small_log):
    """The channel schemas carry the FileDescriptorSet: no clothsim code is needed to decode."""
    with open(small_log, "rb") as f:
        summary = make_reader(f).get_summary()
    topics = {c.topic: summary.schemas[c.schema_id] for c in summary.channels.values()}
    assert set(topics) == {"/scene", "/cloth/topology", "/colliders", "/cloth/frame", "/solver/stats"}
    assert all(s.encoding == "protobuf" and s.name.startswith("clothsim.") for s in topics.values())
    assert all(c.message_encoding == "protobuf" for c in summary.channels.values())
    frames = _decoded_frames(small_log)
    assert len(frames) == 40
    log = open_log(small_log)  # schema version 2: the embedded schema shows the arrays as numbers
    assert all(np.array_equal(np.asarray(decoded.positions, dtype=np.float32),
                              log.frame(decoded.frame).positions.ravel()) for _, _, decoded in frames)


def _chunk_codecs_and_messages(path):
    from mcap.records import Chunk, Message
    from mcap.stream_reader import StreamReader
    with open(path, "rb") as f:
        records = list(StreamReader(f, skip_magic=False, emit_chunks=True).records)
    with open(path, "rb") as f:
        messages = [(m.channel_id, m.log_time, m.data) for m in StreamReader(f).records if isinstance(m, Message)]
    return {r.compression for r in records if isinstance(r, Chunk)}, messages


@pytest.mark.parametrize("compression", ["zstd", "none"])
def test_every_compression_holds_the_same_messages(small_log, tmp_path, run_cli, compression):
    """--compression changes the chunks only: the messages (bar SolverStats' wall time) and what clothsim
    reads back are those of the default, lz4."""
    other = tmp_path / f"{compression}.mcap"
    set_args = [arg for override in SMALL for arg in ("--set", override)]
    result = run_cli("simulate", "pinned2", "--frames", "40", "--out", str(other), "--quiet",
                     "--compression", compression, *set_args)
    assert result.returncode == 0, result.stderr
    codecs, messages = _chunk_codecs_and_messages(other)
    default_codecs, default_messages = _chunk_codecs_and_messages(small_log)
    assert default_codecs == {"lz4"} and codecs == {"" if compression == "none" else compression}
    assert len(messages) == len(default_messages) == 3 + 2 * 40
    frames = {m[0] for m in default_messages if len(m[2]) > 1000}  # /cloth/frame (and the topology)
    assert [m for m in messages if m[0] in frames] == [m for m in default_messages if m[0] in frames]
    a, b = open_log(small_log), open_log(other)
    assert all(np.array_equal(a.frame(i).positions, b.frame(i).positions) for i in range(40))


def test_log_time_is_the_frames_sim_time_in_nanoseconds(small_log):
    frames = _decoded_frames(small_log)
    for log_time, publish_time, decoded in frames:
        assert log_time == publish_time == frame_time_ns(decoded.frame, 90)
    assert frames[0][0] == 0


def test_fetch_by_index(small_log):
    log = open_log(small_log)
    assert log.frame(17).frame == 17
    assert [f.frame for f in log.frames(5, 20, 5)] == [5, 10, 15]


def test_fetch_by_time(small_log):
    assert [f.frame for f in open_log(small_log).frames_between(0.1, 0.2)] == list(range(9, 19))


def test_stats_are_per_frame(small_log):
    log = open_log(small_log)
    assert log.stats(3)["substeps"] == 30 and log.stats(0)["substeps"] == 0


def test_a_frame_past_the_end_is_an_index_error(small_log):
    with pytest.raises(IndexError):
        open_log(small_log).frame(40)


def test_duration_is_first_to_last_frame(small_log):
    assert open_log(small_log).duration == pytest.approx(39 / 90)


def test_memory_stays_flat_whatever_the_frame_count(tmp_path, reference_scene):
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
def test_damaged_logs_give_a_clear_error_or_what_is_readable(small_log, tmp_path, damage, run_cli):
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
    if damage != "flipped":  # nothing of a clothsim log is left to show
        assert result.returncode == 2 and result.stderr.startswith(f"clothsim info: error: {bad}: "), result.stderr
    elif result.returncode == 0:  # what is readable, with the damage said: every flipped chunk fails its CRC
        header, *lines = result.stdout.splitlines()
        assert "damaged" in header, result.stdout
        assert any(line.split()[:1] == ["warning"] and "corrupt" in line for line in lines), result.stdout
    else:
        assert result.returncode == 2 and str(bad) in result.stderr


def test_wrong_schema_mcap_is_rejected(tmp_path):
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
