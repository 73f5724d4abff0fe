"""Meshes the renderer draws besides the cloth triangles: the sphere, the plane quad, collider meshes, the spring lines, and the
cloth's per-vertex tangents. Every mesh has positions, normals, uvs and tangents (xyz + handedness in w)."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

SPRING_KINDS = ("structural", "shearing", "bending")
# each mass links back to these grid neighbours (dx, dy), as the reference builds its springs
SPRING_OFFSETS = {"structural": ((-1, 0), (0, -1)),
                  "shearing": ((-1, -1), (1, -1)),
                  "bending": ((-2, 0), (0, -2))}
SPHERE_RENDER_SCALE = 0.92  # the reference draws spheres a little smaller so the cloth never dips into them
PLANE_HALF_SIZE = 2.0


@dataclass
class Mesh:
    positions: np.ndarray  # (V, 3) float32
    normals: np.ndarray  # (V, 3) float32
    uvs: np.ndarray  # (V, 2) float32
    tangents: np.ndarray  # (V, 4) float32
    triangles: np.ndarray  # (T, 3) uint32
    lines: np.ndarray  # (L, 2) uint32, the edges the wireframe shader draws


def _handedness(normals, d_du, d_dv) -> np.ndarray:
    """+1 where (tangent, normal x tangent) follows (d/du, d/dv), -1 where the uv frame is mirrored."""
    w = np.sign(np.einsum("ij,ij->i", np.cross(normals, d_du), d_dv))
    w[w == 0] = 1.0
    return w


def _unit(v) -> np.ndarray:
    length = np.linalg.norm(v, axis=-1, keepdims=True)
    return v / np.where(length > 0, length, 1.0)


def sphere_mesh(num_lat: int = 40, num_lon: int = 40) -> Mesh:
    """A unit sphere as a latitude/longitude grid; the seam column is doubled so uv runs 0..1 around it."""
    if num_lat < 2 or num_lon < 3:
        raise ValueError(f"sphere needs at least 2 latitude and 3 longitude bands, got {num_lat}x{num_lon}")
    polar = np.linspace(0.0, np.pi, num_lat + 1)[:, None]
    azimuth = np.linspace(0.0, 2 * np.pi, num_lon + 1)[None, :]
    sp, cp, sa, ca = np.sin(polar), np.cos(polar), np.sin(azimuth), np.cos(azimuth)
    ones = np.ones_like(sp * sa)
    normals = np.stack([sp * sa, cp * ones, sp * ca], axis=-1).reshape(-1, 3)
    d_du = np.stack([ca * ones, 0 * ones, -sa * ones], axis=-1).reshape(-1, 3)  # along the azimuth, also at poles
    d_dv = np.stack([cp * sa, -sp * ones, cp * ca], axis=-1).reshape(-1, 3)
    u, v = np.meshgrid(np.linspace(0, 1, num_lon + 1), np.linspace(0, 1, num_lat + 1))
    row = num_lon + 1
    a = (np.arange(num_lat)[:, None] * row + np.arange(num_lon)[None, :]).ravel()
    triangles = np.concatenate([np.stack([a, a + row, a + 1], 1), np.stack([a + 1, a + row, a + row + 1], 1)])
    lines = np.concatenate([np.stack([a, a + 1], 1), np.stack([a, a + row], 1)])
    return Mesh(normals.astype(np.float32), normals.astype(np.float32),
                np.stack([u.ravel(), v.ravel()], 1).astype(np.float32),
                np.c_[d_du, _handedness(normals, d_du, d_dv)].astype(np.float32),
                triangles.astype(np.uint32), lines.astype(np.uint32))


def plane_mesh(point, normal, half_size: float = PLANE_HALF_SIZE, grid_lines: int = 8) -> Mesh:
    """A square of side 2*half_size centred on `point`, facing `normal`; one uv unit per metre."""
    n = _unit(np.asarray(normal, dtype=np.float64))
    helper = np.array([1.0, 0.0, 0.0]) if abs(n[0]) < 0.9 else np.array([0.0, 0.0, 1.0])
    s = _unit(np.cross(helper, n))
    t = np.cross(n, s)
    corners_st = np.array([[-1, -1], [1, -1], [-1, 1], [1, 1]], dtype=np.float64) * half_size
    positions = np.asarray(point, dtype=np.float64) + corners_st[:, :1] * s + corners_st[:, 1:] * t
    # wireframe: an outline and a few interior lines, as extra vertices on the square's edges
    ticks = np.linspace(-half_size, half_size, grid_lines + 1)
    ends = [(a * s + -half_size * t, a * s + half_size * t) for a in ticks] + \
           [(-half_size * s + b * t, half_size * s + b * t) for b in ticks]
    line_points = np.asarray(point, dtype=np.float64) + np.array(ends).reshape(-1, 3)
    all_positions = np.r_[positions, line_points]
    count = len(all_positions)
    normals = np.tile(n, (count, 1))
    local = np.c_[(all_positions - point) @ s, (all_positions - point) @ t]
    tangents = np.c_[np.tile(s, (count, 1)), np.ones(count)]
    lines = 4 + np.arange(len(line_points)).reshape(-1, 2)
    return Mesh(all_positions.astype(np.float32), normals.astype(np.float32), local.astype(np.float32),
                tangents.astype(np.float32), np.array([[0, 1, 2], [1, 3, 2]], dtype=np.uint32),
                lines.astype(np.uint32))


def spring_lines(num_width_points: int, num_height_points: int, kind: str) -> np.ndarray:
    """(S, 2) vertex pairs of one spring kind on the cloth grid (vertex index = y * width + x)."""
    if kind not in SPRING_OFFSETS:
        raise ValueError(f"unknown spring kind {kind!r}: one of {', '.join(SPRING_KINDS)}")
    y, x = np.divmod(np.arange(num_width_points * num_height_points), num_width_points)
    pairs = []
    for dx, dy in SPRING_OFFSETS[kind]:
        px, py = x + dx, y + dy
        ok = (px >= 0) & (px < num_width_points) & (py >= 0)
        pairs.append(np.stack([y[ok] * num_width_points + x[ok], py[ok] * num_width_points + px[ok]], 1))
    return np.concatenate(pairs).astype(np.uint32)


def cloth_tangents(positions, normals, num_width_points: int, num_height_points: int) -> np.ndarray:
    """(N, 4) tangents along u (the grid's x) with the handedness of v (its y), from finite differences."""
    grid = np.asarray(positions, dtype=np.float32).reshape(num_height_points, num_width_points, 3)
    d_du = np.gradient(grid, axis=1).reshape(-1, 3) if num_width_points > 1 else np.tile([1, 0, 0], (grid.size // 3, 1))
    d_dv = np.gradient(grid, axis=0).reshape(-1, 3) if num_height_points > 1 else np.tile([0, 0, 1], (grid.size // 3, 1))
    return np.c_[d_du, _handedness(np.asarray(normals, dtype=np.float32), d_du, d_dv)].astype(np.float32)


def triangle_mesh(vertices, triangles, normals) -> Mesh:
    """A collider's triangles as given (no uvs or tangents: the colliders' material needs none)."""
    vertices = np.asarray(vertices, dtype=np.float32).reshape(-1, 3)
    n = vertices.shape[0]
    return Mesh(vertices, np.asarray(normals, dtype=np.float32).reshape(n, 3), np.zeros((n, 2), np.float32),
                np.zeros((n, 4), np.float32), np.asarray(triangles, dtype=np.uint32).reshape(-1, 3),
                np.zeros((0, 2), np.uint32))


def gl_matrix(m: np.ndarray) -> bytes:
    return np.ascontiguousarray(m.T, dtype="f4").tobytes()  # GLSL matrices are column-major


def model_matrix(translation=(0, 0, 0), scale=1.0) -> np.ndarray:
    m = np.identity(4) * scale
    m[3, 3] = 1.0
    m[:3, 3] = translation
    return m


def posed(placed: list, poses) -> list:
    """Model matrices of objects moved rigidly: pose @ placed for each 4 x 4 pose given, the placement itself
    where the pose is None or missing (a still collider in a moving scene)."""
    poses = list(poses) + [None] * (len(placed) - len(poses))
    return [m if pose is None else np.asarray(pose) @ m for m, pose in zip(placed, poses)]
