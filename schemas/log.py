"""The clothsim log: MCAP with protobuf messages. Writer for `simulate`, reader for everything downstream.

Channels (each stores the FileDescriptorSet of cloth.proto as its schema):
  /scene            clothsim.Scene          once, t = 0
  /cloth/topology   clothsim.ClothTopology  once, t = 0
  /cloth/frame      clothsim.ClothFrame     every frame
  /solver/stats     clothsim.SolverStats    every frame
log_time = publish_time = sim_time in integer nanoseconds. A `clothsim.run` metadata record written on close
says how the run ended. A log without a summary (the writer was killed) is read by scanning its complete
chunks: the "recovered" path.
"""
from __future__ import annotations

import io
import json
import os
import struct
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterator

import numpy as np
from mcap.data_stream import ReadDataStream
from mcap.opcode import Opcode
from mcap.reader import make_reader
from mcap.records import Channel, Chunk, Message
from mcap.stream_reader import breakup_chunk
from mcap.writer import CompressionType, Writer

from schemas import messages

SCHEMA_VERSION = 1
TOPIC_SCENE, TOPIC_TOPOLOGY = "/scene", "/cloth/topology"
TOPIC_FRAME, TOPIC_STATS = "/cloth/frame", "/solver/stats"
TOPICS = {TOPIC_SCENE: messages.Scene, TOPIC_TOPOLOGY: messages.ClothTopology,
          TOPIC_FRAME: messages.ClothFrame, TOPIC_STATS: messages.SolverStats}
RUN_METADATA = "clothsim.run"
MAGIC = b"\x89MCAP0\r\n"
STATS_FIELDS = ("substeps", "wall_time", "kinetic_energy", "max_strain", "constraint_corrections",
                "object_contacts", "self_contacts")


class LogError(ValueError):
    """A log that cannot be read; the message is one line naming the file."""


def frame_time_ns(frame: int, frames_per_sec: float) -> int:
    """log_time of a frame: its sim_time in integer nanoseconds, the same on every run."""
    return int(round(frame * 1_000_000_000 / frames_per_sec))


def _f32(a, cols) -> bytes:
    return np.ascontiguousarray(a, dtype="<f4").reshape(-1, cols).tobytes()


def _u32(a) -> bytes:
    return np.ascontiguousarray(a, dtype="<u4").tobytes()


class LogWriter:
    """Writes frames as they come; memory stays flat. Use as a context manager, or call close()."""

    def __init__(self, stream, chunk_size: int = 1 << 20):
        self._stream = stream
        self._mcap = Writer(stream, chunk_size=chunk_size, compression=CompressionType.ZSTD)
        self._mcap.start(profile="", library="clothsim")
        schema_ids = {cls.DESCRIPTOR.full_name: None for cls in TOPICS.values()}
        for name in schema_ids:
            schema_ids[name] = self._mcap.register_schema(name=name, encoding="protobuf",
                                                          data=messages.DESCRIPTOR_SET)
        self._channels = {topic: self._mcap.register_channel(topic=topic, message_encoding="protobuf",
                                                             schema_id=schema_ids[cls.DESCRIPTOR.full_name])
                          for topic, cls in TOPICS.items()}
        self._sequence = {topic: 0 for topic in TOPICS}
        self.frames_written = 0
        self.frames_per_sec = None
        self.closed = False

    def _add(self, topic, message, log_time):
        data = message.SerializeToString(deterministic=True)
        self._mcap.add_message(channel_id=self._channels[topic], log_time=log_time, publish_time=log_time,
                               data=data, sequence=self._sequence[topic])
        self._sequence[topic] += 1

    def write_header(self, scene: dict, solver: dict, source: str, versions: dict,
                     num_width_points: int, num_height_points: int, triangles, uvs, pinned) -> None:
        self.frames_per_sec = float(scene["simulation"]["frames_per_sec"])
        self._add(TOPIC_SCENE, messages.Scene(
            scene_json=json.dumps(scene, sort_keys=True), solver_json=json.dumps(solver, sort_keys=True),
            schema_version=SCHEMA_VERSION, source=source, clothsim_version=versions.get("clothsim", ""),
            numpy_version=versions.get("numpy", ""), numba_version=versions.get("numba", "")), 0)
        triangles = np.asarray(triangles)
        self._add(TOPIC_TOPOLOGY, messages.ClothTopology(
            num_width_points=num_width_points, num_height_points=num_height_points,
            triangles=_u32(triangles), uvs=_f32(uvs, 2), pinned=_u32(pinned),
            num_vertices=num_width_points * num_height_points, num_triangles=triangles.shape[0]), 0)
        self._mcap.flush()  # the header gets a chunk of its own, so even a run killed at once leaves it readable

    def write_frame(self, frame: int, sim_time: float, positions, normals, stats: dict) -> None:
        t = frame_time_ns(frame, self.frames_per_sec)
        self._add(TOPIC_FRAME, messages.ClothFrame(frame=frame, sim_time=sim_time,
                                                   positions=_f32(positions, 3), normals=_f32(normals, 3)), t)
        self._add(TOPIC_STATS, messages.SolverStats(frame=frame, sim_time=sim_time,
                                                    **{k: stats[k] for k in STATS_FIELDS}), t)
        self.frames_written += 1
        self._stream.flush()  # a completed chunk reaches the disk at once, for a killed run to keep it

    def close(self, status: str = "complete", reason: str = "") -> None:
        if self.closed:
            return
        self.closed = True
        self._mcap.add_metadata(RUN_METADATA, {"status": status, "frames": str(self.frames_written),
                                               "reason": reason, "schema_version": str(SCHEMA_VERSION)})
        self._mcap.finish()
        self._stream.flush()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close("complete" if exc[0] is None else "failed", "" if exc[1] is None else str(exc[1]))


@dataclass
class Topology:
    num_width_points: int
    num_height_points: int
    triangles: np.ndarray  # (M, 3) uint32
    uvs: np.ndarray  # (N, 2) float32
    pinned: np.ndarray  # (K,) uint32

    @property
    def num_vertices(self) -> int:
        return self.num_width_points * self.num_height_points


@dataclass
class LogFrame:
    frame: int
    sim_time: float
    positions: np.ndarray  # (N, 3) float32
    normals: np.ndarray  # (N, 3) float32


@dataclass
class _ChunkRef:
    offset: int  # file offset of the chunk record's opcode
    start: int  # message_start_time
    end: int  # message_end_time


@dataclass
class LogReader:
    """What a log holds. Build with open_log(); frames are read on demand, by the chunk index."""
    path: Path
    scene: dict
    solver: dict
    source: str
    versions: dict
    schema_version: int
    topology: Topology
    frame_count: int
    frame_times: list  # log_time of each frame, in frame order
    finalised: bool  # footer and summary present
    recovered: bool  # read by scanning, the summary was missing or unreadable
    run: dict  # the clothsim.run metadata: status, frames, reason ({} if missing)
    warnings: list = field(default_factory=list)
    size_bytes: int = 0
    _chunks: list = field(default_factory=list, repr=False)
    _channels: dict = field(default_factory=dict, repr=False)  # channel id -> topic
    _cache: tuple = field(default=(None, None), repr=False)

    @property
    def frames_per_sec(self) -> float:
        return float(self.scene["simulation"]["frames_per_sec"])

    @property
    def duration(self) -> float:
        return (self.frame_count - 1) / self.frames_per_sec if self.frame_count else 0.0

    def _chunk_messages(self, ref: _ChunkRef):
        if self._cache[0] is ref:
            return self._cache[1]
        with open(self.path, "rb") as f:
            f.seek(ref.offset + 9)
            chunk = Chunk.read(ReadDataStream(f))
        out = {}
        for record in breakup_chunk(chunk, validate_crc=True):  # flipped bytes must not replay as garbage
            if isinstance(record, Channel):
                self._channels[record.id] = record.topic
            elif isinstance(record, Message):
                topic = self._channels.get(record.channel_id)
                if topic in (TOPIC_FRAME, TOPIC_STATS):
                    out[(topic, record.log_time)] = record.data
        self._cache = (ref, out)
        return out

    def _message(self, topic: str, frame: int):
        if not 0 <= frame < self.frame_count:
            raise IndexError(f"{self.path}: frame {frame} is outside 0..{self.frame_count - 1}")
        t = self.frame_times[frame]
        for ref in self._chunks:
            if ref.start <= t <= ref.end:
                data = self._chunk_messages(ref).get((topic, t))
                if data is not None:
                    return TOPICS[topic].FromString(data)
        raise LogError(f"{self.path}: frame {frame} is indexed but its {topic} message is missing")

    def frame(self, index: int) -> LogFrame:
        msg = self._message(TOPIC_FRAME, index)
        n = self.topology.num_vertices
        return LogFrame(int(msg.frame), float(msg.sim_time),
                        np.frombuffer(msg.positions, dtype="<f4").reshape(n, 3),
                        np.frombuffer(msg.normals, dtype="<f4").reshape(n, 3))

    def frames(self, start: int = 0, stop: int | None = None, step: int = 1) -> Iterator[LogFrame]:
        for i in range(*slice(start, stop, step).indices(self.frame_count)):
            yield self.frame(i)

    def frames_between(self, t0: float, t1: float) -> Iterator[LogFrame]:
        """Frames with t0 <= sim_time <= t1."""
        lo, hi = int(round(t0 * 1e9)), int(round(t1 * 1e9))
        for i, t in enumerate(self.frame_times):
            if lo <= t <= hi:
                yield self.frame(i)

    def stats(self, index: int) -> dict:
        msg = self._message(TOPIC_STATS, index)
        return {"frame": int(msg.frame), "sim_time": float(msg.sim_time),
                **{k: getattr(msg, k) for k in STATS_FIELDS}}

    def verify(self) -> list:
        """Read every chunk once with its CRC checked; corrupt ones are added to (and returned from) warnings."""
        before = len(self.warnings)
        for ref in self._chunks:
            if ref.start <= ref.end:
                _read_chunk_records(self, ref)
        self._cache = (None, None)
        return self.warnings[before:]

    def iter_stats(self, start: int = 0, stop: int | None = None, step: int = 1) -> Iterator[dict]:
        for i in range(*slice(start, stop, step).indices(self.frame_count)):
            yield self.stats(i)


def _scan_chunks(f, size: int, warnings: list):
    """Walk the records from the start; return (chunk refs, complete?). Stops at the first broken record."""
    f.seek(len(MAGIC))
    refs, pos = [], len(MAGIC)
    while pos + 9 <= size:
        head = f.read(9)
        if len(head) < 9:
            break
        opcode, length = head[0], struct.unpack("<Q", head[1:])[0]
        if pos + 9 + length > size:
            warnings.append(f"truncated record at byte {pos}: kept the {len(refs)} complete chunks before it")
            return refs, False
        if opcode == Opcode.CHUNK:
            body = f.read(length)
            start, end = struct.unpack("<QQ", body[:16])
            refs.append(_ChunkRef(pos, start, end))
        elif opcode == Opcode.DATA_END:
            return refs, True
        else:
            f.seek(length, io.SEEK_CUR)
        pos += 9 + length
    warnings.append(f"log ends without a data-end record: kept {len(refs)} complete chunks")
    return refs, False


def open_log(path) -> LogReader:
    """Open a log by its index; fall back to scanning complete chunks when the summary is missing."""
    path = Path(path)
    try:
        size = path.stat().st_size
        f = open(path, "rb")
    except FileNotFoundError:
        raise LogError(f"{path}: no such log file") from None
    except OSError as exc:
        raise LogError(f"{path}: cannot read: {exc.strerror or exc}") from None
    with f:
        if size < len(MAGIC) or f.read(len(MAGIC)) != MAGIC:
            raise LogError(f"{path}: not an MCAP file ({'empty' if size == 0 else 'bad magic bytes'})")
        warnings, summary, run = [], None, {}
        try:
            f.seek(0)
            reader = make_reader(f)
            summary = reader.get_summary()
            if summary is not None:
                run = next((dict(m.metadata) for m in reader.iter_metadata() if m.name == RUN_METADATA), {})
        except Exception as exc:  # a torn or corrupted footer/summary: recover from the chunks
            summary = None
            warnings.append(f"summary unreadable ({exc.__class__.__name__}), recovered by scanning")
        if summary is not None and summary.chunk_indexes:
            chunks = [_ChunkRef(c.chunk_start_offset, c.message_start_time, c.message_end_time)
                      for c in summary.chunk_indexes]
            recovered = False
        else:
            if summary is not None:
                warnings.append("summary has no chunk index, recovered by scanning")
            chunks, _ = _scan_chunks(f, size, warnings)
            recovered = True
    log = LogReader(path=path, scene={}, solver={}, source="", versions={}, schema_version=0, topology=None,
                    frame_count=0, frame_times=[], finalised=summary is not None and not recovered,
                    recovered=recovered, run=run, warnings=warnings, size_bytes=size, _chunks=chunks)
    counts = None
    if not recovered:
        log._channels = {cid: ch.topic for cid, ch in summary.channels.items()}
    if not recovered and summary.statistics is not None:
        counts = dict(summary.statistics.channel_message_counts)
    _read_contents(log, counts)
    return log


def _read_chunk_records(log: LogReader, ref: _ChunkRef):
    try:
        with open(log.path, "rb") as f:
            f.seek(ref.offset + 9)
            chunk = Chunk.read(ReadDataStream(f))
        return breakup_chunk(chunk, validate_crc=True)
    except Exception as exc:
        log.warnings.append(f"chunk at byte {ref.offset} is corrupt ({exc.__class__.__name__}): skipped")
        ref.start, ref.end = 1, 0  # never matches a time again
        return []


def _read_contents(log: LogReader, frame_counts: dict | None) -> None:
    """Decode the header messages from the first chunks. With the summary's message counts the frames are
    known from the index; without them (recovery) every chunk is read once to list the frames it holds."""
    scene_msg = topo_msg = None
    frame_times = {}
    for ref in log._chunks:
        if frame_counts is not None and scene_msg is not None and topo_msg is not None:
            break
        for record in _read_chunk_records(log, ref):
            if isinstance(record, Channel):
                log._channels[record.id] = record.topic
            elif isinstance(record, Message):
                topic = log._channels.get(record.channel_id)
                try:
                    if topic == TOPIC_SCENE and scene_msg is None:
                        scene_msg = messages.Scene.FromString(record.data)
                    elif topic == TOPIC_TOPOLOGY and topo_msg is None:
                        topo_msg = messages.ClothTopology.FromString(record.data)
                    elif topic == TOPIC_FRAME and frame_counts is None:
                        frame_times.setdefault(messages.ClothFrame.FromString(record.data).frame, record.log_time)
                except Exception:
                    raise LogError(f"{log.path}: {topic} message does not decode as clothsim's schema") from None
    if scene_msg is None or topo_msg is None:
        raise LogError(f"{log.path}: not a clothsim log (no readable {TOPIC_SCENE} and {TOPIC_TOPOLOGY})")
    if scene_msg.schema_version > SCHEMA_VERSION:
        raise LogError(f"{log.path}: written by a newer clothsim (log schema {scene_msg.schema_version}, "
                       f"this reader knows {SCHEMA_VERSION})")
    try:
        log.scene, log.solver = json.loads(scene_msg.scene_json), json.loads(scene_msg.solver_json)
        fps = float(log.scene["simulation"]["frames_per_sec"])
    except (ValueError, KeyError, TypeError):
        raise LogError(f"{log.path}: {TOPIC_SCENE}: scene_json is not a clothsim scene") from None
    log.source, log.schema_version = scene_msg.source, scene_msg.schema_version
    log.versions = {"clothsim": scene_msg.clothsim_version, "numpy": scene_msg.numpy_version,
                    "numba": scene_msg.numba_version}
    nw, nh = topo_msg.num_width_points, topo_msg.num_height_points
    try:
        log.topology = Topology(nw, nh, np.frombuffer(topo_msg.triangles, dtype="<u4").reshape(-1, 3),
                                np.frombuffer(topo_msg.uvs, dtype="<f4").reshape(nw * nh, 2),
                                np.frombuffer(topo_msg.pinned, dtype="<u4"))
    except ValueError:
        raise LogError(f"{log.path}: {TOPIC_TOPOLOGY}: array sizes do not match the grid") from None
    if frame_counts is not None:
        frame_id = next((cid for cid, topic in log._channels.items() if topic == TOPIC_FRAME), None)
        count = frame_counts.get(frame_id, 0)
        log.frame_count = count
        log.frame_times = [frame_time_ns(i, fps) for i in range(count)]
    else:
        # frames in order, stopping at the first gap: a reader never silently skips a frame
        count = 0
        while count in frame_times:
            count += 1
        if count < len(frame_times):
            log.warnings.append(f"frames after {count - 1} are unreachable (frame {count} is missing)")
        log.frame_count = count
        log.frame_times = [frame_times[i] for i in range(count)]
    log._cache = (None, None)


def atomic_exclusive_open(path: Path, force: bool):
    """Open a new log for writing: refuse to overwrite without force."""
    flags = os.O_WRONLY | os.O_CREAT | (os.O_TRUNC if force else os.O_EXCL)
    return os.fdopen(os.open(path, flags, 0o644), "wb")
