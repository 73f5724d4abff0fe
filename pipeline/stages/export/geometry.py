"""The colliders' shapes as the exports draw them: a plane is a large square quad about its point."""
from __future__ import annotations

import numpy as np

PLANE_HALF_SIZE = 5.0  # times the cloth's larger side, at least this many metres


def plane_axes(normal) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(u, v, n): unit vectors with u x v = n, the plane's own frame."""
    n = np.asarray(normal, dtype=np.float64)
    n = n / np.linalg.norm(n)
    helper = np.array([1.0, 0.0, 0.0]) if abs(n[0]) < 0.9 else np.array([0.0, 0.0, 1.0])
    u = np.cross(helper, n)
    u /= np.linalg.norm(u)
    return u, np.cross(n, u), n


def plane_half_size(cloth: dict) -> float:
    return PLANE_HALF_SIZE * max(1.0, float(cloth.get("width", 1.0)), float(cloth.get("height", 1.0)))


def plane_quad(point, normal, cloth: dict) -> np.ndarray:
    """(4, 3) corners, counter-clockwise seen from the side the normal points to."""
    u, v, _ = plane_axes(normal)
    s, p = plane_half_size(cloth), np.asarray(point, dtype=np.float64)
    return np.array([p + s * (-u - v), p + s * (u - v), p + s * (u + v), p + s * (-u + v)])


def plane_rotation(normal) -> np.ndarray:
    """The quaternion (x, y, z, w) turning +z onto the plane's normal (and x, y onto its u, v)."""
    u, v, n = plane_axes(normal)
    return rotation_to_quaternion(np.column_stack([u, v, n]))


def rotation_to_quaternion(m: np.ndarray) -> np.ndarray:
    """(x, y, z, w) of a proper rotation matrix."""
    trace = m[0, 0] + m[1, 1] + m[2, 2]
    if trace > 0:
        s = 2.0 * np.sqrt(trace + 1.0)
        q = [(m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s, 0.25 * s]
    else:
        i = int(np.argmax(np.diag(m)))
        j, k = (i + 1) % 3, (i + 2) % 3
        s = 2.0 * np.sqrt(1.0 + m[i, i] - m[j, j] - m[k, k])
        q = [0.0, 0.0, 0.0, (m[k, j] - m[j, k]) / s]
        q[i], q[j], q[k] = 0.25 * s, (m[j, i] + m[i, j]) / s, (m[k, i] + m[i, k]) / s
    q = np.asarray(q)
    return q / np.linalg.norm(q)
