"""LogReader: what a log holds, read through the chunk index. open_log() builds one, recovering a log
without a summary by scanning its complete chunks (recovery.py). It reads logs of schema versions 1 and 2 (the
same bytes) and 3 (/colliders), and checks what it reads (checks.py): the topology on open, each frame as it is read."""
from __future__ import annotations

import json
from bisect import bisect_left, bisect_right
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterator

import numpy as np
from mcap.reader import make_reader
from mcap.records import Channel, Message, Schema

from schemas.log import checks, colliders
from schemas.log.chunks import ChunkRef, chunk_records, chunk_records_or_skip, skip_corrupt
from schemas.log.format import (COLLIDERS_SINCE, MAGIC, READABLE_VERSIONS, RUN_METADATA, STATS_FIELDS,
                                TOPIC_COLLIDERS, TOPIC_FRAME, TOPIC_POSES, TOPIC_SCENE, TOPIC_STATS, TOPIC_TOPOLOGY,
                                WIRE_TOPICS, LogContentError, LogError, frame_time_ns)
from schemas.log.recovery import frames_in_order, scan_chunks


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
    run: dict  # the clothsim.run metadata: status, frames, reason, warm_up_s where written ({} if missing)
    warnings: list = field(default_factory=list)
    size_bytes: int = 0
    colliders: list = field(default_factory=list)  # schemas.log.colliders.Collider, in the solver's order
    _chunks: list = field(default_factory=list, repr=False)
    _channels: dict = field(default_factory=dict, repr=False)  # channel id -> topic
    _cache: tuple = field(default=(None, None), repr=False)

    @property
    def frames_per_sec(self) -> float:
        return float(self.scene["simulation"]["frames_per_sec"])

    @property
    def duration(self) -> float:
        return (self.frame_count - 1) / self.frames_per_sec if self.frame_count else 0.0

    def _chunk_messages(self, ref: ChunkRef):
        # one chunk decoded at a time: frames read in order decompress each chunk once
        if self._cache[0] is ref:
            return self._cache[1]
        out, frame_times = {}, []
        for record in chunk_records(self.path, ref):
            if isinstance(record, Channel):
                self._channels[record.id] = record.topic
            elif isinstance(record, Message):
                topic = self._channels.get(record.channel_id)
                if topic in (TOPIC_FRAME, TOPIC_STATS, TOPIC_POSES):
                    out[(topic, record.log_time)] = record.data
                    if topic == TOPIC_FRAME:
                        frame_times.append(record.log_time)
        checks.check_frame_order(self.path, frame_times, self.frames_per_sec)
        self._cache = (ref, out)
        return out

    def _message(self, topic: str, frame: int):
        if not 0 <= frame < self.frame_count:
            raise IndexError(f"{self.path}: frame {frame} is outside 0..{self.frame_count - 1}")
        t, covered = self.frame_times[frame], False
        for ref in self._chunks:
            if ref.start <= t <= ref.end:
                covered = True
                data = self._chunk_messages(ref).get((topic, t))
                if data is not None:
                    return WIRE_TOPICS[topic].FromString(data)
        if covered and not self.recovered:  # the chunks that span its time were read and hold no such message
            raise LogContentError(f"{self.path}: {topic} frame {frame}: log_time: no message at {t} ns = frame / fps")
        raise LogError(f"{self.path}: frame {frame} is indexed but its {topic} message is missing")

    def frame(self, index: int) -> LogFrame:
        msg = self._message(TOPIC_FRAME, index)
        positions, normals = checks.frame_arrays(self.path, index, msg, self.topology.num_vertices,
                                                 self.frames_per_sec)
        return LogFrame(int(msg.frame), float(msg.sim_time), positions, normals)

    @property
    def colliders_move(self) -> bool:
        """Whether the log holds /colliders/poses (schema 4: a run in which a collider moves)."""
        return TOPIC_POSES in self._channels.values()

    def collider_poses(self, index: int):
        """(names, (C, 12) float64 poses: R row-major, then b) of frame `index`, or None where nothing moves."""
        if not self.colliders_move:
            return None
        msg = self._message(TOPIC_POSES, index)
        return checks.pose_arrays(self.path, index, msg)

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
        checks.check_stats(self.path, index, msg, self.frames_per_sec)
        return {"frame": int(msg.frame), "sim_time": float(msg.sim_time),
                **{k: getattr(msg, k) for k in STATS_FIELDS}}

    def verify(self) -> list:
        """Read every chunk once with its CRC and size checked, and check every frame and stats message in it.
        A corrupt chunk is added to (and returned from) warnings, its frames skipped; a malformed message raises
        LogContentError."""
        before = len(self.warnings)
        for ref in self._chunks:
            if ref.start > ref.end:
                continue
            try:
                held = self._chunk_messages(ref)
            except LogContentError:
                raise
            except Exception as exc:
                skip_corrupt(ref, exc, self.warnings)
                continue
            n, fps = self.topology.num_vertices, self.frames_per_sec
            for i in range(bisect_left(self.frame_times, ref.start), bisect_right(self.frame_times, ref.end)):
                frame, stats = (held.get((topic, self.frame_times[i])) for topic in (TOPIC_FRAME, TOPIC_STATS))
                if frame is not None:
                    checks.frame_arrays(self.path, i, WIRE_TOPICS[TOPIC_FRAME].FromString(frame), n, fps)
                if stats is not None:
                    checks.check_stats(self.path, i, WIRE_TOPICS[TOPIC_STATS].FromString(stats), fps)
        self._cache = (None, None)
        return self.warnings[before:]

    def iter_stats(self, start: int = 0, stop: int | None = None, step: int = 1) -> Iterator[dict]:
        for i in range(*slice(start, stop, step).indices(self.frame_count)):
            yield self.stats(i)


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
            chunks = [ChunkRef(c.chunk_start_offset, c.message_start_time, c.message_end_time)
                      for c in summary.chunk_indexes]
            recovered = False
        else:
            if summary is not None:
                warnings.append("summary has no chunk index, recovered by scanning")
            chunks, _ = scan_chunks(f, size, warnings)
            recovered = True
    log = LogReader(path=path, scene={}, solver={}, source="", versions={}, schema_version=0, topology=None,
                    frame_count=0, frame_times=[], finalised=summary is not None and not recovered,
                    recovered=recovered, run=run, warnings=warnings, size_bytes=size, _chunks=chunks)
    counts = None
    schema_names = {}  # topic -> the name of its schema, which must be clothsim's own message
    if not recovered:
        log._channels = {cid: ch.topic for cid, ch in summary.channels.items()}
        schema_names = {ch.topic: summary.schemas[ch.schema_id].name for ch in summary.channels.values()
                        if ch.schema_id in summary.schemas}
    if not recovered and summary.statistics is not None:
        counts = dict(summary.statistics.channel_message_counts)
    _read_contents(log, counts, schema_names)
    return log


def _read_contents(log: LogReader, frame_counts: dict | None, schema_names: dict) -> None:
    """Decode the header messages from the first chunks. With the summary's message counts the frames are
    known from the index; without them (recovery) every chunk is read once to list the frames it holds."""
    scene_msg = topo_msg = colliders_data = None

    def header_read():
        return scene_msg is not None and topo_msg is not None and (
            colliders_data is not None or scene_msg.schema_version < COLLIDERS_SINCE)

    frame_times, schemas = {}, {}
    for ref in log._chunks:
        if frame_counts is not None and header_read():
            break
        for record in chunk_records_or_skip(log.path, ref, log.warnings):
            if isinstance(record, Schema):
                schemas[record.id] = record.name
            elif isinstance(record, Channel):
                log._channels[record.id] = record.topic
                if record.schema_id in schemas:  # a schema record outside the chunks is not seen here
                    schema_names.setdefault(record.topic, schemas[record.schema_id])
            elif isinstance(record, Message):
                topic = log._channels.get(record.channel_id)
                try:
                    if topic == TOPIC_SCENE and scene_msg is None:
                        scene_msg = WIRE_TOPICS[TOPIC_SCENE].FromString(record.data)
                    elif topic == TOPIC_TOPOLOGY and topo_msg is None:
                        topo_msg = WIRE_TOPICS[TOPIC_TOPOLOGY].FromString(record.data)
                    elif topic == TOPIC_COLLIDERS and colliders_data is None:
                        colliders_data = record.data
                    elif topic == TOPIC_FRAME and frame_counts is None:
                        frame = WIRE_TOPICS[TOPIC_FRAME].FromString(record.data).frame
                        frame_times.setdefault(frame, record.log_time)
                except Exception:
                    raise LogError(f"{log.path}: {topic} message does not decode as clothsim's schema") from None
    if scene_msg is None or topo_msg is None:
        raise LogError(f"{log.path}: not a clothsim log (no readable {TOPIC_SCENE} and {TOPIC_TOPOLOGY})")
    if scene_msg.schema_version > max(READABLE_VERSIONS):
        raise LogError(f"{log.path}: written by a newer clothsim (log schema {scene_msg.schema_version}, "
                       f"this reader knows {', '.join(map(str, READABLE_VERSIONS))})")
    checks.check_schema_names(log.path, schema_names)  # after the version: a newer log may name others
    try:
        log.scene, log.solver = json.loads(scene_msg.scene_json), json.loads(scene_msg.solver_json)
        fps = float(log.scene["simulation"]["frames_per_sec"])
    except (ValueError, KeyError, TypeError):
        raise LogError(f"{log.path}: {TOPIC_SCENE}: scene_json is not a clothsim scene") from None
    log.source, log.schema_version = scene_msg.source, scene_msg.schema_version
    log.versions = {"clothsim": scene_msg.clothsim_version, "numpy": scene_msg.numpy_version,
                    "numba": scene_msg.numba_version}
    if not isinstance(log.scene.get("cloth"), dict):
        raise LogError(f"{log.path}: {TOPIC_SCENE}: scene_json is not a clothsim scene (no cloth)")
    log.topology = Topology(int(topo_msg.num_width_points), int(topo_msg.num_height_points),
                            *checks.topology_arrays(log.path, topo_msg, log.scene["cloth"]))
    if colliders_data is not None:
        try:
            log.colliders = colliders.decode(log.path, colliders_data)
        except LogContentError:
            raise
        except Exception:
            raise LogError(f"{log.path}: {TOPIC_COLLIDERS} message does not decode as clothsim's schema") from None
    elif log.schema_version >= COLLIDERS_SINCE:
        raise LogError(f"{log.path}: no readable {TOPIC_COLLIDERS} (schema version {log.schema_version} writes one)")
    else:
        log.colliders = colliders.from_scene(log.scene)
    if frame_counts is not None:
        frame_id = next((cid for cid, topic in log._channels.items() if topic == TOPIC_FRAME), None)
        count = frame_counts.get(frame_id, 0)
        log.frame_times = [frame_time_ns(i, fps) for i in range(count)]
    else:
        log.frame_times = frames_in_order(frame_times, log.warnings)
    log.frame_count = len(log.frame_times)
    log._cache = (None, None)
