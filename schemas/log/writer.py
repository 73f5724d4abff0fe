"""LogWriter: the log `simulate` writes, one frame at a time.

Messages are serialised through the WIRE classes (arrays as bytes straight from numpy); the channels declare
cloth.proto's own schema, in which those bytes are packed repeated numbers."""
from __future__ import annotations

import json

import numpy as np
from mcap.writer import CompressionType, IndexType, Writer

from schemas import messages
from schemas.log import colliders
from schemas.log.batch import MAX_BYTES, FrameBatch
from schemas.log.format import (MOTION_TOPICS, POSES_KEY, RUN_METADATA, SCHEMA_VERSION, STATS_FIELDS,
                                TOPIC_COLLIDERS, TOPIC_FRAME, TOPIC_POSES, TOPIC_SCENE, TOPIC_STATS, TOPIC_TOPOLOGY,
                                TOPICS, WIRE_TOPICS, f32_bytes, f64_bytes, frame_time_ns, u32_bytes)

# The mcap writer's default (ALL) adds an attachment index group even with no attachment, which checkers such
# as `pymcap-cli doctor` reject as a summary offset pointing at a missing group: name what a log holds.
INDEX_TYPES = IndexType.CHUNK | IndexType.MESSAGE | IndexType.METADATA
# Chunk compression, by the name `--compression` takes. lz4 is the default because a frame is mostly float
# mantissas that no compressor shrinks much: measured on pinned2 50x50, a 1 MB chunk took 10.5 ms in zstd
# (to 0.68 of its size) and 1.9 ms in lz4 (0.82), so the log cost 0.75 against 0.41 ms of a ~10 ms frame.
# Every MCAP reader reads both (lz4 is a dependency of mcap itself); zstd keeps files 20 % smaller.
COMPRESSIONS = {"lz4": CompressionType.LZ4, "zstd": CompressionType.ZSTD, "none": CompressionType.NONE}
DEFAULT_COMPRESSION = "lz4"
# Two frames a chunk at 50x50 (a chunk closes once it passes the size; a 128x128 frame is one by itself). Against
# 1 MB chunks, measured on pinned2 50x50 in five pairs of runs: the write took 0.60-0.66 against 0.73-1.09 ms a
# frame (the buffers stay in cache), fetching one frame 0.45-0.55 against 1.9-2.2 ms, and the file is 0.2 %
# larger. A killed run loses the frames held back (FrameBatch: under a second of them) and its open chunk.
CHUNK_SIZE = 1 << 16


class LogWriter:
    """Writes frames a few at a time (FrameBatch); memory stays flat. Use as a context manager, or call close()."""

    def __init__(self, stream, chunk_size: int = CHUNK_SIZE, compression: str = DEFAULT_COMPRESSION,
                 batch_bytes: int = MAX_BYTES):
        """compression: a key of COMPRESSIONS. The message bytes are the same whichever it is. batch_bytes: how
        much frame data to hold back and write in a row; 0 writes every frame as it comes."""
        self._stream = stream
        self._batch = FrameBatch(batch_bytes)
        self._mcap = Writer(stream, chunk_size=chunk_size, compression=COMPRESSIONS[compression],
                            index_types=INDEX_TYPES)
        self._mcap.start(profile="", library="clothsim")
        schema_ids = {cls.DESCRIPTOR.full_name: None for cls in TOPICS.values()}
        for name in schema_ids:
            schema_ids[name] = self._mcap.register_schema(name=name, encoding="protobuf",
                                                          data=messages.DESCRIPTOR_SET)
        self._channels = {topic: self._mcap.register_channel(topic=topic, message_encoding="protobuf",
                                                             schema_id=schema_ids[cls.DESCRIPTOR.full_name])
                          for topic, cls in TOPICS.items()}
        self._sequence = {topic: 0 for topic in TOPICS}
        self.frames_written = 0  # frames encoded into the log (the batch may hold more)
        self.frames_per_sec = None
        self.closed = False

    def _motion_channel(self, topic):
        """The channel of a topic only a moving scene has, made on its first message: a still scene's log
        holds no trace of it."""
        if topic not in self._channels:
            name = MOTION_TOPICS[topic].DESCRIPTOR.full_name
            schema = self._mcap.register_schema(name=name, encoding="protobuf", data=messages.DESCRIPTOR_SET)
            self._channels[topic] = self._mcap.register_channel(topic=topic, message_encoding="protobuf",
                                                                schema_id=schema)
            self._sequence[topic] = 0

    def _add(self, topic, message, log_time):
        self._add_data(topic, message.SerializeToString(deterministic=True), log_time)  # same run, same bytes

    def _add_data(self, topic, data, log_time):
        self._mcap.add_message(channel_id=self._channels[topic], log_time=log_time, publish_time=log_time,
                               data=data, sequence=self._sequence[topic])
        self._sequence[topic] += 1

    def write_header(self, scene: dict, solver: dict, source: str, versions: dict,
                     num_width_points: int, num_height_points: int, triangles, uvs, pinned, meshes=()) -> None:
        """meshes: (world-space vertices, triangles, closed) of each of the scene's `mesh` entries, in order."""
        self.frames_per_sec = float(scene["simulation"]["frames_per_sec"])
        self._add(TOPIC_SCENE, WIRE_TOPICS[TOPIC_SCENE](
            scene_json=json.dumps(scene, sort_keys=True), solver_json=json.dumps(solver, sort_keys=True),
            schema_version=SCHEMA_VERSION, source=source, clothsim_version=versions.get("clothsim", ""),
            numpy_version=versions.get("numpy", ""), numba_version=versions.get("numba", "")), 0)
        triangles = np.asarray(triangles)
        self._add(TOPIC_TOPOLOGY, WIRE_TOPICS[TOPIC_TOPOLOGY](
            num_width_points=num_width_points, num_height_points=num_height_points,
            triangles=u32_bytes(triangles), uvs=f32_bytes(uvs, 2), pinned=u32_bytes(pinned),
            num_vertices=num_width_points * num_height_points, num_triangles=triangles.shape[0]), 0)
        self._add_data(TOPIC_COLLIDERS, colliders.encode(colliders.from_scene(scene, meshes)), 0)
        self._mcap.flush()  # the header gets a chunk of its own, so even a run killed at once leaves it readable
        self._stream.flush()  # and it reaches the file at once, for a live view or a follower to read it back

    def write_frame(self, frame: int, sim_time: float, positions, normals, stats: dict) -> None:
        """Takes a copy of the arrays; the frame reaches the log with the batch it is in."""
        if self.closed:
            raise ValueError("the log is closed")
        if not self._batch.fits(positions, normals):
            self.flush_frames()
        if self._batch.add(frame, sim_time, positions, normals, stats):
            self.flush_frames()

    def flush_frames(self) -> None:
        """Encode and write the frames held back; a chunk they complete reaches the disk."""
        for held in self._batch.take():
            self._encode_frame(*held)
        self._stream.flush()  # a completed chunk reaches the disk at once, for a killed run to keep it

    def _encode_frame(self, frame: int, sim_time: float, message, stats: dict) -> None:
        t = frame_time_ns(frame, self.frames_per_sec)
        self._add_data(TOPIC_FRAME, message, t)
        self._add(TOPIC_STATS, WIRE_TOPICS[TOPIC_STATS](frame=frame, sim_time=sim_time,
                                                        **{k: stats[k] for k in STATS_FIELDS}), t)
        if stats.get(POSES_KEY) is not None:
            names, poses = stats[POSES_KEY]
            self._motion_channel(TOPIC_POSES)
            self._add(TOPIC_POSES, WIRE_TOPICS[TOPIC_POSES](frame=frame, sim_time=sim_time, colliders=list(names),
                                                            poses=f64_bytes(poses, 12)), t)
        self.frames_written += 1

    def close(self, status: str = "complete", reason: str = "", warm_up_s: float | None = None) -> None:
        """Write the run record and the summary; a second call does nothing. warm_up_s: the seconds spent loading
        (or compiling) the kernels before frame 0, kept out of every frame's wall_time."""
        if self.closed:
            return
        self.closed = True
        self.flush_frames()
        record = {"status": status, "frames": str(self.frames_written), "reason": reason,
                  "schema_version": str(SCHEMA_VERSION)}
        if warm_up_s is not None:
            record["warm_up_s"] = f"{warm_up_s:.6f}"
        self._mcap.add_metadata(RUN_METADATA, record)
        self._mcap.finish()
        self._stream.flush()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close("complete" if exc[0] is None else "failed", "" if exc[1] is None else str(exc[1]))
