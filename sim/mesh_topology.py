"""A collider mesh's topology, from its arrays: whether it is closed, the shared vertices a triangle soup
leaves unsaid, the angle-weighted pseudo-normals that tell a closed mesh's inside (Baerentzen and Aanaes
2005)."""
from __future__ import annotations

import numpy as np

from sim.kernels.mesh_build import corner_cosines, half_edge_twins, pseudo_normal_sums


def is_closed(triangles: np.ndarray) -> bool:
    """Every directed edge once and its reverse once: a closed, consistently wound surface."""
    triangles = np.ascontiguousarray(triangles, dtype=np.int64)
    return bool((half_edge_twins(triangles, int(triangles.max()) + 1) >= 0).all())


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


def pseudo_normals(vertices, triangles, normals, twins=None):
    """Angle-weighted vertex normals and per-triangle edge normals (the sum of the two faces') of a closed
    mesh, whose half_edge_twins may be given. The angles are numpy's arccos, whose last bits numba's libm call
    would not give."""
    triangles = np.ascontiguousarray(triangles, dtype=np.int64)
    angles = np.arccos(np.clip(corner_cosines(vertices, triangles), -1.0, 1.0))
    twins = half_edge_twins(triangles, vertices.shape[0]) if twins is None else twins
    return pseudo_normal_sums(triangles, normals, angles, twins, vertices.shape[0])
