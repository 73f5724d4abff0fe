"""What every log holds and how its values are spelled: topics, the run record, the frame clock, encoders.

Writer, reader and recovery all read these, so a change to the contract is made once, here."""
from __future__ import annotations

import numpy as np

from schemas import messages

# 2: the arrays are packed repeated numbers, the same bytes as version 1's bytes fields
# 3: /colliders, every collider once (mesh colliders' world-space vertices and triangles); older logs' colliders
#    are read from their scene
# 4: /colliders/poses, every collider's pose every frame of a run in which one moves (issue 23); absent
#    otherwise, so a reader of 3 reads the rest of a version 4 log as before
SCHEMA_VERSION = 4
READABLE_VERSIONS = (1, 2, 3, 4)
COLLIDERS_SINCE = 3
TOPIC_SCENE, TOPIC_TOPOLOGY, TOPIC_COLLIDERS = "/scene", "/cloth/topology", "/colliders"
TOPIC_FRAME, TOPIC_STATS = "/cloth/frame", "/solver/stats"
TOPIC_POSES = "/colliders/poses"  # every frame, only in a run where a collider moves: its channel is made then
TOPICS = {TOPIC_SCENE: messages.Scene, TOPIC_TOPOLOGY: messages.ClothTopology,
          TOPIC_COLLIDERS: messages.Colliders, TOPIC_FRAME: messages.ClothFrame,
          TOPIC_STATS: messages.SolverStats}
MOTION_TOPICS = {TOPIC_POSES: messages.ColliderPoses}
WIRE_TOPICS = {topic: messages.WIRE[cls.DESCRIPTOR.name]
               for topic, cls in {**TOPICS, **MOTION_TOPICS}.items()}  # what we parse
POSES_KEY = "collider_poses"  # a frame's stats may carry (names, (C, 12) poses) under this key: the writer logs it
RUN_METADATA = "clothsim.run"
MAGIC = b"\x89MCAP0\r\n"
STATS_FIELDS = ("substeps", "wall_time", "kinetic_energy", "max_strain", "constraint_corrections",
                "object_contacts", "self_contacts")


class LogError(ValueError):
    """A log that cannot be read; the message is one line naming the file."""


class LogContentError(LogError):
    """A log that reads but breaks the contract (a vertex index past the cloth, a NaN, a frame out of place):
    one line naming the file, the topic, the frame where there is one, and the field."""


def frame_time_ns(frame: int, frames_per_sec: float) -> int:
    """log_time of a frame: its sim_time in integer nanoseconds, the same on every run."""
    return int(round(frame * 1_000_000_000 / frames_per_sec))


def f32_bytes(a, cols) -> bytes:
    """float32 little-endian, row-major, whatever dtype or layout the caller's array has."""
    return np.ascontiguousarray(a, dtype="<f4").reshape(-1, cols).tobytes()


def f64_bytes(a, cols) -> bytes:
    return np.ascontiguousarray(a, dtype="<f8").reshape(-1, cols).tobytes()


def u32_bytes(a) -> bytes:
    return np.ascontiguousarray(a, dtype="<u4").tobytes()
