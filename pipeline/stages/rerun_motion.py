"""Moving colliders in rerun: each is an entity of its own under /world/moving, drawn once (static) at its
placement in the scene, with a Transform3D per frame on the timeline from the log's /colliders/poses."""
from __future__ import annotations

import numpy as np
import rerun as rr

from pipeline.stages.collider_motion import entity_name, frame_poses, moving_colliders, quaternion

MOVING = "/world/moving"


def moving_path(name: str) -> str:
    return f"{MOVING}/{entity_name(name)}"


def log_moving_static(rec: rr.RecordingStream, log, shapes: dict) -> None:
    """shapes: name -> the archetype that draws it at its scene placement (rerun_entities makes them)."""
    for name in moving_colliders(log.scene):
        if name in shapes:
            rec.log(moving_path(name), shapes[name], static=True)


def send_poses(rec: rr.RecordingStream, log, indexes: list, frames: list) -> None:
    """One Transform3D column per moving collider over a batch of frames (log frame numbers `frames`)."""
    names = moving_colliders(log.scene)
    if not names or not log.colliders_move:
        return
    poses = [frame_poses(log, index) for index in frames]
    for name in names:
        matrices = [p.get(name, np.identity(4)) for p in poses]
        rec.send_columns(moving_path(name), indexes, rr.Transform3D.columns(
            translation=np.array([m[:3, 3] for m in matrices]),
            quaternion=np.array([quaternion(m[:3, :3]) for m in matrices])))
