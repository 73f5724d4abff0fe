"""Keyframed rigid paths, the one evaluator that moving colliders, moving pins and the log's poses share.

A path is a list of keyframes (t, offset, rotation) and a pivot. Between keyframes the offset (metres) and the
rotation (degrees about x, then y, then z, fixed axes: R = Rz Ry Rx) are linear in time; before the first
keyframe and after the last the pose is held; a repeating path starts over after its last keyframe. The pose
moves a point p of the object's rest placement to R (p - pivot) + pivot + offset = R p + b, with
b = pivot + offset - R pivot; it is stored as 12 numbers: R row-major, then b.

Every path of a model lives in one PathTable (keyframes concatenated), so a kernel takes one argument however
many paths there are.
"""
from typing import NamedTuple

import numpy as np
from numba import njit

POSE_SIZE = 12  # R (3 x 3, row-major), then b
IDENTITY_POSE = np.array([1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0])


class PathTable(NamedTuple):
    start: np.ndarray  # (Q + 1,) int64: path q's keyframes are start[q]:start[q + 1]
    times: np.ndarray  # (K,) float64, seconds, non-decreasing within a path
    offsets: np.ndarray  # (K, 3) float64, metres
    angles: np.ndarray  # (K, 3) float64, radians about x, y, z
    pivots: np.ndarray  # (Q, 3) float64
    repeat: np.ndarray  # (Q,) bool

    @property
    def count(self) -> int:
        return self.pivots.shape[0]


def path_table(paths) -> PathTable:
    """PathTable of `paths`: dicts with "keyframes" ([{"t", "offset", "rotation"}, ...], rotation in degrees),
    "pivot" (3 numbers, resolved by the caller) and "repeat" (bool)."""
    keys = [k for p in paths for k in p["keyframes"]]
    start = np.cumsum([0] + [len(p["keyframes"]) for p in paths]).astype(np.int64)
    return PathTable(
        start=start,
        times=np.array([float(k["t"]) for k in keys], dtype=np.float64).reshape(-1),
        offsets=np.array([k.get("offset", [0.0, 0.0, 0.0]) for k in keys], dtype=np.float64).reshape(-1, 3),
        angles=np.radians(np.array([k.get("rotation", [0.0, 0.0, 0.0]) for k in keys],
                                   dtype=np.float64).reshape(-1, 3)),
        pivots=np.array([p["pivot"] for p in paths], dtype=np.float64).reshape(-1, 3),
        repeat=np.array([bool(p.get("repeat", False)) for p in paths], dtype=np.bool_))


def is_still(path: dict) -> bool:
    """A path whose every keyframe is the rest pose: the model leaves it out, so it costs nothing and changes
    no bit of the run."""
    return all(not any(k.get("offset", [0, 0, 0])) and not any(k.get("rotation", [0, 0, 0]))
               for k in path["keyframes"])


@njit(cache=True, error_model="numpy")
def path_pose(table, q, t, out):
    """out[:12] = the pose of path q at time t (seconds)."""
    k0, k1 = table.start[q], table.start[q + 1]
    times = table.times
    first, last = times[k0], times[k1 - 1]
    if table.repeat[q] and t > last and last > first:
        t = first + (t - first) % (last - first)
    # the segment [a, a + 1] holding t, and how far along it t is; held before the first and after the last
    a, w = k0, 0.0
    if t >= last:
        a = k1 - 1
    elif t > first:
        a = k0
        while times[a + 1] <= t:
            a += 1
        span = times[a + 1] - times[a]
        w = (t - times[a]) / span
    b = a + 1 if w > 0.0 else a
    ox = table.offsets[a, 0] + w * (table.offsets[b, 0] - table.offsets[a, 0])
    oy = table.offsets[a, 1] + w * (table.offsets[b, 1] - table.offsets[a, 1])
    oz = table.offsets[a, 2] + w * (table.offsets[b, 2] - table.offsets[a, 2])
    ax = table.angles[a, 0] + w * (table.angles[b, 0] - table.angles[a, 0])
    ay = table.angles[a, 1] + w * (table.angles[b, 1] - table.angles[a, 1])
    az = table.angles[a, 2] + w * (table.angles[b, 2] - table.angles[a, 2])
    cx, sx, cy, sy, cz, sz = np.cos(ax), np.sin(ax), np.cos(ay), np.sin(ay), np.cos(az), np.sin(az)
    out[0], out[1], out[2] = cz * cy, cz * sy * sx - sz * cx, cz * sy * cx + sz * sx
    out[3], out[4], out[5] = sz * cy, sz * sy * sx + cz * cx, sz * sy * cx - cz * sx
    out[6], out[7], out[8] = -sy, cy * sx, cy * cx
    px, py, pz = table.pivots[q, 0], table.pivots[q, 1], table.pivots[q, 2]
    out[9] = px + ox - (out[0] * px + out[1] * py + out[2] * pz)
    out[10] = py + oy - (out[3] * px + out[4] * py + out[5] * pz)
    out[11] = pz + oz - (out[6] * px + out[7] * py + out[8] * pz)


@njit(cache=True, error_model="numpy")
def apply_pose(pose, x, y, z):
    """The point (x, y, z) of the rest placement, moved by `pose`."""
    return (pose[0] * x + pose[1] * y + pose[2] * z + pose[9],
            pose[3] * x + pose[4] * y + pose[5] * z + pose[10],
            pose[6] * x + pose[7] * y + pose[8] * z + pose[11])


@njit(cache=True, error_model="numpy")
def rotate(pose, x, y, z):
    """The direction (x, y, z) turned by `pose` (no translation)."""
    return (pose[0] * x + pose[1] * y + pose[2] * z,
            pose[3] * x + pose[4] * y + pose[5] * z,
            pose[6] * x + pose[7] * y + pose[8] * z)


@njit(cache=True, error_model="numpy")
def carry(now, before, x, y, z):
    """Where the object's material point at (x, y, z) under pose `before` is under pose `now`:
    R_now R_before^T (p - b_before) + b_now."""
    lx, ly, lz = x - before[9], y - before[10], z - before[11]
    rx = before[0] * lx + before[3] * ly + before[6] * lz
    ry = before[1] * lx + before[4] * ly + before[7] * lz
    rz = before[2] * lx + before[5] * ly + before[8] * lz
    return apply_pose(now, rx, ry, rz)


def poses_at(table: PathTable, t: float) -> np.ndarray:
    """(Q, 12) poses of every path at time t."""
    out = np.empty((table.count, POSE_SIZE))
    for q in range(table.count):
        path_pose(table, q, float(t), out[q])
    return out


@njit(cache=True, error_model="numpy")
def to_rest(pose, x, y, z):
    """The point of the rest placement that `pose` takes to (x, y, z): R^T (p - b)."""
    lx, ly, lz = x - pose[9], y - pose[10], z - pose[11]
    return (pose[0] * lx + pose[3] * ly + pose[6] * lz,
            pose[1] * lx + pose[4] * ly + pose[7] * lz,
            pose[2] * lx + pose[5] * ly + pose[8] * lz)
