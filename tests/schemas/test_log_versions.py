"""Log schema versions 2 and 3: the arrays declared as packed numbers, the same bytes as version 1, which stays readable.
The MCAP container itself passes `pymcap-cli doctor`, and a chunk that lies about its size is reported."""
from __future__ import annotations

import shutil
import struct
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap.writer import IndexType, Writer
from mcap_protobuf.decoder import DecoderFactory

from schemas import messages
from schemas.log import (SCHEMA_VERSION, TOPIC_FRAME, TOPIC_TOPOLOGY, LogError, LogWriter, frame_time_ns,
                         open_log)

GOLDEN_NAMES = ["pinned2", "pinned4", "plane", "selfCollision", "sphere"]


def _copy_as_v2(golden: Path, out: Path) -> None:
    """Write the golden log's scene, topology and frames again with today's writer."""
    log = open_log(golden)
    topo = log.topology
    with open(out, "wb") as f, LogWriter(f) as writer:
        writer.write_header(log.scene, log.solver, log.source, log.versions, topo.num_width_points,
                            topo.num_height_points, topo.triangles, topo.uvs, topo.pinned)
        for i in range(log.frame_count):
            frame, stats = log.frame(i), log.stats(i)
            writer.write_frame(i, frame.sim_time, frame.positions, frame.normals, stats)


def _raw(path: Path, topic: str) -> list:
    with open(path, "rb") as f:
        return [m.data for _, _, m in make_reader(f).iter_messages(topics=[topic])]


def _decoded(path: Path, topic: str) -> list:
    """Messages decoded by mcap-protobuf-support from the log's embedded schema: no clothsim code."""
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        return [d for _, _, _, d in reader.iter_decoded_messages(topics=[topic])]


@pytest.fixture(scope="module")
def fresh_v2(tmp_path_factory, golden_dir) -> Path:
    path = tmp_path_factory.mktemp("v2") / "sphere.mcap"
    _copy_as_v2(golden_dir / "sphere.mcap", path)
    return path


@pytest.mark.parametrize("name", GOLDEN_NAMES)
def test_golden_logs_stay_version_1_and_read_in_full(name, golden_dir):
    log = open_log(golden_dir / f"{name}.mcap")
    assert log.schema_version == 1 and log.finalised
    assert log.verify() == []  # every chunk and every frame passes the reader's checks


def test_version_1_arrays_read_as_their_own_embedded_schema_says(golden_dir):
    path = golden_dir / "sphere.mcap"
    log = open_log(path)
    decoded = _decoded(path, TOPIC_FRAME)
    assert isinstance(decoded[-1].positions, bytes)  # version 1 declared bytes
    for i in (0, len(decoded) - 1):
        assert np.array_equal(np.frombuffer(decoded[i].positions, "<f4").reshape(-1, 3), log.frame(i).positions)


def test_a_fresh_log_is_the_current_version(fresh_v2):
    log = open_log(fresh_v2)
    assert SCHEMA_VERSION == 4 and log.schema_version == 4 and log.run["schema_version"] == "4"


def test_older_logs_colliders_come_from_their_scene(golden_dir):
    """Versions 1 and 2 have no /colliders: their planes and spheres, named as version 3 names them."""
    sphere, plane = open_log(golden_dir / "sphere.mcap"), open_log(golden_dir / "plane.mcap")
    assert [(c.name, c.kind, c.center, c.radius) for c in sphere.colliders] == \
        [("sphere[0]", "sphere", tuple(s["origin"]), s["radius"]) for s in sphere.scene["sphere"]]
    assert [(c.name, c.normal) for c in plane.colliders] == [("plane[0]", tuple(plane.scene["plane"][0]["normal"]))]


def test_version_3_writes_the_bytes_version_1_wrote(fresh_v2, golden_dir):
    """Same arrays in, byte-identical frame and topology messages out: only the declared schema changed (and
    version 3 adds /colliders beside them)."""
    golden = golden_dir / "sphere.mcap"
    for topic in (TOPIC_TOPOLOGY, TOPIC_FRAME):
        assert _raw(fresh_v2, topic) == _raw(golden, topic), topic


def test_version_2_positions_equal_version_1s(fresh_v2, golden_dir):
    old, new = open_log(golden_dir / "sphere.mcap"), open_log(fresh_v2)
    assert new.frame_count == old.frame_count
    for i in range(new.frame_count):
        assert np.array_equal(new.frame(i).positions, old.frame(i).positions)


def test_any_protobuf_reader_sees_numbers_in_version_2(fresh_v2):
    log = open_log(fresh_v2)
    topology = _decoded(fresh_v2, TOPIC_TOPOLOGY)[0]
    assert list(topology.triangles[:6]) == log.topology.triangles.ravel()[:6].tolist()
    assert np.array_equal(np.asarray(topology.uvs, np.float32), log.topology.uvs.ravel())
    last = _decoded(fresh_v2, TOPIC_FRAME)[-1]
    assert np.array_equal(np.asarray(last.positions, np.float32), log.frame(log.frame_count - 1).positions.ravel())
    assert np.array_equal(np.asarray(last.normals, np.float32), log.frame(log.frame_count - 1).normals.ravel())


def test_a_newer_schema_version_is_refused(tmp_path, make_scene):
    path = tmp_path / "v4.mcap"
    with open(path, "wb") as f:
        writer = Writer(f)
        writer.start()
        sid = writer.register_schema("clothsim.Scene", "protobuf", messages.DESCRIPTOR_SET)
        cid = writer.register_channel("/scene", "protobuf", sid)
        writer.add_message(cid, 0, messages.Scene(scene_json="{}", schema_version=SCHEMA_VERSION + 1)
                           .SerializeToString(), 0)
        tid = writer.register_channel("/cloth/topology", "protobuf", sid)
        writer.add_message(tid, 0, messages.ClothTopology().SerializeToString(), 0)
        writer.finish()
    with pytest.raises(LogError, match=f"newer clothsim .log schema {SCHEMA_VERSION + 1}, this reader knows 1, 2, 3,"):
        open_log(path)


def _doctor():
    pytest.importorskip("pymcap_cli", reason="pymcap-cli (the test extra) checks the MCAP container")
    exe = Path(sys.executable).with_name("pymcap-cli")
    return str(exe) if exe.exists() else shutil.which("pymcap-cli")


@pytest.fixture(scope="module")
def simulated(tmp_path_factory, run_cli) -> Path:
    """A log as `clothsim simulate` writes it today."""
    path = tmp_path_factory.mktemp("sim") / "pinned2.mcap"
    result = run_cli("simulate", "pinned2", "--frames", "12", "--out", str(path), "--quiet",
                     "--set", "cloth.num_width_points=8", "--set", "cloth.num_height_points=8",
                     "--set", "cloth.pinned=[[0, 0], [7, 0]]")
    assert result.returncode == 0, result.stderr
    return path


def test_pymcap_doctor_passes_on_a_fresh_log(simulated):
    result = subprocess.run([_doctor(), "doctor", str(simulated)], capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stdout + result.stderr
    said = " ".join(result.stdout.split())
    assert "passed MCAP doctor" in said and "error" not in said and "warning" not in said, said


def test_pymcap_doctor_rejects_the_mcap_writers_default_index_types(tmp_path):
    """Why the writer names its index types: the default (ALL) writes an attachment index with no attachment."""
    path = tmp_path / "default.mcap"
    with open(path, "wb") as f:
        writer = Writer(f, index_types=IndexType.ALL)
        writer.start()
        writer.add_message(writer.register_channel("/x", "json", writer.register_schema("x", "jsonschema", b"{}")),
                           0, b"{}", 0)
        writer.finish()
    result = subprocess.run([_doctor(), "doctor", str(path)], capture_output=True, text=True, timeout=120)
    assert result.returncode != 0 and "SUMMARY_OFFSET_WITHOUT_GROUP" in result.stdout


def test_info_prints_the_schema_version(simulated, golden_dir, run_cli):
    assert f"log schema v{SCHEMA_VERSION}" in run_cli("info", str(simulated)).stdout
    assert "log schema v1" in run_cli("info", str(golden_dir / "pinned2.mcap")).stdout


def _lie_about_a_chunk_size(src: Path, dst: Path, by: int) -> int:
    """Copy the log, adding `by` to the declared uncompressed size of its last chunk; returns that chunk's offset."""
    with open(src, "rb") as f:
        offset = make_reader(f).get_summary().chunk_indexes[-1].chunk_start_offset
    data = bytearray(src.read_bytes())
    at = offset + 9 + 16  # opcode and length, then message_start_time and message_end_time
    declared = struct.unpack_from("<Q", data, at)[0]
    struct.pack_into("<Q", data, at, declared + by)
    dst.write_bytes(bytes(data))
    return offset


@pytest.mark.parametrize("by", [1, -1, 1 << 40])
def test_info_reports_a_chunk_whose_declared_size_is_false(simulated, tmp_path, run_cli, by):
    bad = tmp_path / "lying.mcap"
    offset = _lie_about_a_chunk_size(simulated, bad, by)
    result = run_cli("info", str(bad))
    assert result.returncode == 0 and "Traceback" not in result.stderr, result.stderr
    assert f"chunk at byte {offset} declares" in result.stdout and "damaged" in result.stdout, result.stdout


def test_frame_times_of_a_fresh_log_are_the_frame_clock(fresh_v2):
    log = open_log(fresh_v2)
    assert log.frame_times == [frame_time_ns(i, log.frames_per_sec) for i in range(log.frame_count)]


def _compressed(codec: str, records: bytes, content_size: bool) -> bytes:
    import lz4.frame
    import zstandard
    if codec == "lz4":
        return lz4.frame.compress(records, store_size=content_size)
    return zstandard.ZstdCompressor(write_content_size=content_size).compress(records)


@pytest.mark.parametrize("codec", ["zstd", "lz4"])
@pytest.mark.parametrize("content_size", [True, False])
def test_a_chunk_size_is_checked_with_or_without_the_frames_own(codec, content_size):
    """zstd and lz4 frames may leave their content size out; then the chunk is streamed and its length
    compared."""
    from mcap.records import Chunk

    from schemas.log.chunks import ChunkSizeError, _decompressed
    records = b"\x00" * 1000
    data = _compressed(codec, records, content_size)
    chunk = Chunk(compression=codec, data=data, message_start_time=0, message_end_time=0, uncompressed_crc=0,
                  uncompressed_size=len(records))
    assert _decompressed(chunk, 0).data == records
    chunk.uncompressed_size = 1 << 50  # a petabyte, which must never be allocated
    with pytest.raises(ChunkSizeError, match="declares 1125899906842624 uncompressed bytes"):
        _decompressed(chunk, 0)
