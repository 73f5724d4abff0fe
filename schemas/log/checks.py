"""What the reader checks in what it reads, so that a malformed log is one line, not a wrong picture later.

The topology is checked once, on open; a frame and its stats when they are read, with a few numpy reductions.
Finiteness is one float64 sum an array: NaN and infinity propagate through it and float32 values cannot
overflow it, so it is exact, and on a frame fresh from its chunk it costs a fraction of np.isfinite(a).all()
(bench/export.py measures reading with and without the checks). Every failure is a LogContentError whose one
line names the file, the topic, the frame where there is one, and the field."""
from __future__ import annotations

import math

import numpy as np

from schemas.log.format import TOPIC_FRAME, TOPIC_POSES, TOPIC_STATS, TOPIC_TOPOLOGY, TOPICS, LogContentError

SIM_TIME_TOLERANCE = 1e-9  # relative: sim_time is written as frame / fps, in double precision
FLOAT_STATS = ("wall_time", "kinetic_energy", "max_strain")


def _fail(path, topic: str, frame: int | None, field: str, what: str):
    where = f"{topic}" if frame is None else f"{topic} frame {frame}"
    raise LogContentError(f"{path}: {where}: {field} {what}")


def check_schema_names(path, schema_names: dict) -> None:
    """Each of our topics must declare clothsim's own message as its schema: a tool decoding by the embedded
    schema (Foxglove, mcap-protobuf-support) looks that name up, so a log naming another cannot be read there."""
    for topic, cls in TOPICS.items():
        name, expected = schema_names.get(topic), cls.DESCRIPTOR.full_name
        if name is not None and name != expected:
            _fail(path, topic, None, "schema", f"is named {name!r}, expected {expected!r}")


def _array(path, topic, frame, field, data: bytes, dtype: str, rows: int, cols: int, rows_name: str):
    """data as a (rows, cols) array; its length and (for floats) its finiteness checked."""
    expected = rows * cols * 4
    if len(data) != expected:
        _fail(path, topic, frame, field, f"holds {len(data) // 4} values{' and a stray byte' if len(data) % 4 else ''}"
                                         f", expected {rows_name} {rows} x {cols} = {rows * cols}")
    a = np.frombuffer(data, dtype=dtype).reshape(rows, cols)
    if dtype == "<f4" and not math.isfinite(a.sum(dtype=np.float64)):  # exact: float32s cannot overflow it
        bad = int(np.argwhere(~np.isfinite(a))[0][0])
        _fail(path, topic, frame, field, f"holds NaN or infinity (row {bad}: {a[bad].tolist()})")
    return a


def _indices(path, field: str, a: np.ndarray, n: int, what: str) -> None:
    if a.size and int(a.max()) >= n:
        at = int(np.argmax(a.reshape(len(a), -1).max(axis=1)))
        _fail(path, TOPIC_TOPOLOGY, None, field, f"names vertex {int(a.max())} of a {n}-vertex cloth ({what} {at})")


def topology_arrays(path, msg, cloth: dict):
    """(triangles (M, 3) uint32, uvs (N, 2) float32, pinned (K,) uint32) of a /cloth/topology message, checked
    against the grid it declares and the scene's cloth."""
    nw, nh = int(msg.num_width_points), int(msg.num_height_points)
    for field, declared in (("num_width_points", nw), ("num_height_points", nh)):
        if declared != cloth.get(field):
            _fail(path, TOPIC_TOPOLOGY, None, field, f"is {declared}, but /scene's cloth has {cloth.get(field)}")
    n = nw * nh
    if msg.num_vertices not in (0, n):
        _fail(path, TOPIC_TOPOLOGY, None, "num_vertices", f"is {msg.num_vertices}, not {nw} x {nh} = {n}")
    m = int(msg.num_triangles) if msg.num_triangles else len(msg.triangles) // 12
    triangles = _array(path, TOPIC_TOPOLOGY, None, "triangles", msg.triangles, "<u4", m, 3, "num_triangles")
    uvs = _array(path, TOPIC_TOPOLOGY, None, "uvs", msg.uvs, "<f4", n, 2, "vertices")
    if len(msg.pinned) % 4:
        _fail(path, TOPIC_TOPOLOGY, None, "pinned", f"is {len(msg.pinned)} bytes, not a whole number of uint32")
    pinned = np.frombuffer(msg.pinned, dtype="<u4")
    _indices(path, "triangles", triangles, n, "triangle")
    _indices(path, "pinned", pinned.reshape(-1, 1), n, "entry")
    return triangles, uvs, pinned


def _clock(path, topic: str, index: int, msg, fps: float) -> None:
    if msg.frame != index:
        _fail(path, topic, index, "frame", f"is {msg.frame}: the frames are out of order (the message at "
                                           f"frame {index}'s log_time must be frame {index})")
    expected = index / fps
    if not abs(msg.sim_time - expected) <= SIM_TIME_TOLERANCE * max(1.0, expected):
        _fail(path, topic, index, "sim_time", f"is {msg.sim_time!r}, not frame / fps = {expected!r}")


def frame_arrays(path, index: int, msg, n: int, fps: float):
    """(positions, normals), each (N, 3) float32, of the /cloth/frame message at frame `index`, checked."""
    _clock(path, TOPIC_FRAME, index, msg, fps)
    return (_array(path, TOPIC_FRAME, index, "positions", msg.positions, "<f4", n, 3, "vertices"),
            _array(path, TOPIC_FRAME, index, "normals", msg.normals, "<f4", n, 3, "vertices"))


def check_stats(path, index: int, msg, fps: float) -> None:
    _clock(path, TOPIC_STATS, index, msg, fps)
    for field in FLOAT_STATS:
        if not math.isfinite(getattr(msg, field)):
            _fail(path, TOPIC_STATS, index, field, f"is {getattr(msg, field)}")


def check_frame_order(path, log_times: list, fps: float) -> None:
    """The /cloth/frame messages of one chunk, in file order, must go forward in time."""
    for before, after in zip(log_times, log_times[1:]):
        if after <= before:
            frame, previous = round(after * fps / 1e9), round(before * fps / 1e9)
            _fail(path, TOPIC_FRAME, frame, "log_time", f"comes after frame {previous} in the file: the frames "
                                                        f"are out of order")


def pose_arrays(path, index: int, msg):
    """(names, (C, 12) float64 poses) of a /colliders/poses message, its length and finiteness checked."""
    names, data = list(msg.colliders), msg.poses
    if len(data) != len(names) * 12 * 8:
        _fail(path, TOPIC_POSES, index, "poses", f"holds {len(data) // 8} values, expected colliders "
                                                 f"{len(names)} x 12 = {len(names) * 12}")
    poses = np.frombuffer(data, dtype="<f8").reshape(len(names), 12)
    if not np.isfinite(poses).all():
        _fail(path, TOPIC_POSES, index, "poses", "holds NaN or infinity")
    if int(msg.frame) != index:
        _fail(path, TOPIC_POSES, index, "frame", f"is {msg.frame}")
    return names, poses
