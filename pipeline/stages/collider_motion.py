"""Moving colliders as the stages draw them: which move, and their logged pose at a frame as a 4 x 4 matrix.

The log's /colliders/poses (schema 4) holds, per frame, each collider's rigid pose from its placement in the
scene: p -> R p + b. Every stage draws a collider at its scene placement and then applies this pose, the way
each format animates a transform: rerun a Transform3D per frame, render a model matrix, USD a time-sampled
transform op, Foxglove a FrameTransform."""
from __future__ import annotations

import numpy as np

COLLIDER_KEYS = ("sphere", "plane", "mesh")


def is_still(path: dict) -> bool:
    """Every keyframe is the rest pose (the solver leaves such a path out)."""
    return all(not any(k.get("offset", [0, 0, 0])) and not any(k.get("rotation", [0, 0, 0]))
               for k in path["keyframes"])


def moving_colliders(scene: dict) -> list[str]:
    """Names ("sphere[0]", "plane[1]", the log's own) of the colliders whose motion is not still."""
    return [f"{key}[{i}]" for key in COLLIDER_KEYS for i, entry in enumerate(scene.get(key) or [])
            if entry.get("motion") is not None and not is_still(entry["motion"])]


def entity_name(name: str) -> str:
    """"sphere[0]" -> "sphere_0": the name the exports and viewers already give that collider."""
    key, _, rest = name.partition("[")
    return f"{key}_{rest.rstrip(']')}"


def pose_matrix(pose) -> np.ndarray:
    """12 logged numbers (R row-major, then b) -> the 4 x 4 matrix taking p to R p + b (column vectors)."""
    m = np.identity(4)
    m[:3, :3] = np.asarray(pose[:9], dtype=np.float64).reshape(3, 3)
    m[:3, 3] = pose[9:12]
    return m


def frame_poses(log, index: int) -> dict:
    """name -> 4 x 4 pose of every moving collider at frame `index` ({} for a log where nothing moves)."""
    logged = log.collider_poses(index)
    if logged is None:
        return {}
    moving = set(moving_colliders(log.scene))
    return {name: pose_matrix(pose) for name, pose in zip(*logged) if name in moving}


def quaternion(rotation: np.ndarray) -> tuple:
    """(x, y, z, w) of a 3 x 3 rotation matrix (Shepperd's method: the largest of the four first)."""
    r = np.asarray(rotation, dtype=np.float64)
    t = np.trace(r)
    if t > 0:
        s = 2.0 * np.sqrt(1.0 + t)
        return ((r[2, 1] - r[1, 2]) / s, (r[0, 2] - r[2, 0]) / s, (r[1, 0] - r[0, 1]) / s, 0.25 * s)
    i = int(np.argmax(np.diag(r)))
    j, k = (i + 1) % 3, (i + 2) % 3
    s = 2.0 * np.sqrt(1.0 + r[i, i] - r[j, j] - r[k, k])
    q = [0.0, 0.0, 0.0, (r[k, j] - r[j, k]) / s]
    q[i], q[j], q[k] = 0.25 * s, (r[j, i] + r[i, j]) / s, (r[k, i] + r[i, k]) / s
    return tuple(q)
