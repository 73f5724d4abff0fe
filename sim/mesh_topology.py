"""A collider mesh's topology, from its arrays: whether it is closed, the shared vertices a triangle soup
leaves unsaid, the angle-weighted pseudo-normals that tell a closed mesh's inside (Baerentzen and Aanaes
2005), and the winding number of a point."""
from __future__ import annotations

import numpy as np


def is_closed(triangles: np.ndarray) -> bool:
    """Every directed edge once and its reverse once: a closed, consistently wound surface."""
    directed = np.concatenate([triangles[:, [0, 1]], triangles[:, [1, 2]], triangles[:, [2, 0]]])
    n = int(triangles.max()) + 1
    keys = np.sort(directed[:, 0] * n + directed[:, 1])  # sorted, not np.unique: 5x faster at 300k triangles
    if (keys[1:] == keys[:-1]).any():
        return False
    reverse = directed[:, 1] * n + directed[:, 0]
    found = np.minimum(np.searchsorted(keys, reverse), keys.size - 1)
    return bool((keys[found] == reverse).all())


def shared_vertices(vertices: np.ndarray, triangles: np.ndarray) -> tuple[np.ndarray, np.ndarray, bool]:
    """The mesh with its exactly coincident vertices made one, where its own indexing leaves it open and that
    closes it: a triangle soup (an STL file shares no vertex) or an OBJ split at its texture seams. A mesh
    closed as given, or open either way, keeps the file's vertices; the merged one keeps their first order.
    Returns (vertices, triangles, closed)."""
    if is_closed(triangles):
        return vertices, triangles, True
    unique, first, inverse = np.unique(vertices, axis=0, return_index=True, return_inverse=True)
    if unique.shape[0] == vertices.shape[0]:
        return vertices, triangles, False
    order = np.argsort(first, kind="stable")  # the unique positions in the order the file first gives them
    rank = np.empty_like(order)
    rank[order] = np.arange(order.size)
    merged = np.ascontiguousarray(rank[inverse.reshape(-1)][triangles])
    if not is_closed(merged):
        return vertices, triangles, False
    return np.ascontiguousarray(vertices[first[order]]), merged, True


def pseudo_normals(vertices, triangles, normals):
    """Angle-weighted vertex normals and per-triangle edge normals (the sum of the two faces')."""
    n = vertices.shape[0]
    weighted = []
    for k in range(3):
        p, q, r = (vertices[triangles[:, (k + j) % 3]] for j in range(3))
        u, v = q - p, r - p
        cos = (u * v).sum(1) / np.maximum(np.linalg.norm(u, axis=1) * np.linalg.norm(v, axis=1), 1e-300)
        weighted.append(normals * np.arccos(np.clip(cos, -1.0, 1.0))[:, None])
    corners, weighted = triangles.T.reshape(-1), np.concatenate(weighted)
    # bincount sums each vertex's terms in the order given, as np.add.at would, many times faster
    vertex = np.column_stack([np.bincount(corners, weights=weighted[:, c], minlength=n) for c in range(3)])
    edges = np.concatenate([triangles[:, [0, 1]], triangles[:, [1, 2]], triangles[:, [2, 0]]])
    key = np.minimum(edges[:, 0], edges[:, 1]) * n + np.maximum(edges[:, 0], edges[:, 1])
    _, inverse = np.unique(key, return_inverse=True)
    tiled = np.tile(normals, (3, 1))
    sums = np.column_stack([np.bincount(inverse, weights=tiled[:, c]) for c in range(3)])
    per_edge = sums[inverse].reshape(3, -1, 3).transpose(1, 0, 2).reshape(-1, 9)
    return vertex, np.ascontiguousarray(per_edge)


def winding_number(vertices, triangles, point) -> float:
    """Generalised winding number of a point (van Oosterom and Strackee's solid angles / 4 pi)."""
    a, b, c = (vertices[triangles[:, k]] - point for k in range(3))
    la, lb, lc = (np.linalg.norm(v, axis=1) for v in (a, b, c))
    det = np.einsum("ij,ij->i", a, np.cross(b, c))
    den = la * lb * lc + (a * b).sum(1) * lc + (b * c).sum(1) * la + (c * a).sum(1) * lb
    return float(np.arctan2(det, den).sum() / (2.0 * np.pi))
