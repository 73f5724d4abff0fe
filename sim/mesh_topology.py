"""A collider mesh's topology, from its arrays: whether it is closed, the shared vertices a triangle soup
leaves unsaid, the faces a file winds the wrong way, the caps that close a scan's small holes, and the
angle-weighted pseudo-normals that tell a closed mesh's inside (Baerentzen and Aanaes 2005)."""
from __future__ import annotations

import numpy as np

from sim.kernels.mesh_build import corner_cosines, half_edge_twins, pseudo_normal_sums, winding_flips


def is_closed(triangles: np.ndarray) -> bool:
    """Every directed edge once and its reverse once: a closed, consistently wound surface."""
    triangles = np.ascontiguousarray(triangles, dtype=np.int64)
    return bool((half_edge_twins(triangles, int(triangles.max()) + 1) >= 0).all())


def merged_vertices(vertices: np.ndarray, triangles: np.ndarray):
    """The mesh with its exactly coincident vertices made one, in the order the file first gives them: (vertices,
    triangles), or None where no two vertices coincide."""
    # np.unique(axis=0)'s classes and first indices, from a stable sort by x, y, z: 5x faster at 800k vertices
    by_position = np.lexsort((vertices[:, 2], vertices[:, 1], vertices[:, 0]))
    ordered = vertices[by_position]
    starts = np.ones(len(vertices), dtype=bool)
    starts[1:] = (ordered[1:] != ordered[:-1]).any(axis=1)
    if starts.all():
        return None
    inverse = np.empty(len(vertices), dtype=np.int64)
    inverse[by_position] = np.cumsum(starts) - 1
    first = by_position[starts]  # each position's first index in the file
    order = np.argsort(first, kind="stable")
    rank = np.empty_like(order)
    rank[order] = np.arange(order.size)
    return np.ascontiguousarray(vertices[first[order]]), np.ascontiguousarray(rank[inverse.reshape(-1)][triangles])


def wound_alike(triangles: np.ndarray, vertex_count: int):
    """The triangles with the faces turned that wind against their neighbours (sim.kernels.mesh_build.
    winding_flips), or None where that is not possible or nothing needs turning."""
    flips = winding_flips(np.ascontiguousarray(triangles, dtype=np.int64), vertex_count)
    if not flips.any():
        return None
    out = triangles.copy()
    out[flips] = out[flips][:, [0, 2, 1]]
    return out


def shared_vertices(vertices: np.ndarray, triangles: np.ndarray) -> tuple[np.ndarray, np.ndarray, bool]:
    """The mesh made closed where its file leaves it open only in how it says so: coincident vertices left
    unshared (a triangle soup: an STL file shares no vertex; an OBJ split at its texture seams), faces wound
    against their neighbours (as some scans and exports have them), or both. A mesh closed as given, or open
    either way, keeps the file's vertices and faces; a merged one keeps their first order. Returns (vertices,
    triangles, closed)."""
    if is_closed(triangles):
        return vertices, triangles, True
    merged = merged_vertices(vertices, triangles)
    for v, t in ((vertices, triangles),) + ((merged,) if merged is not None else ()):
        if v is not vertices and is_closed(t):
            return v, t, True
        turned = wound_alike(t, v.shape[0])
        if turned is not None and is_closed(turned):
            return v, turned, True
    return vertices, triangles, False


CAP_LARGEST = 0.25  # a hole is capped where its loop's box spans at most this share of the mesh's box diagonal


def boundary_loops(triangles: np.ndarray, twins: np.ndarray):
    """The loops of a surface's boundary edges (half-edges with no twin), each a vertex array in the order its
    faces run it; None where a vertex starts two boundary edges (the surface is pinched there)."""
    corners = triangles.reshape(-1)
    edges = np.flatnonzero(twins == -1)
    starts = corners[edges].tolist()
    ends = corners[np.where(edges % 3 != 2, edges + 1, edges - 2)].tolist()
    following = dict(zip(starts, ends))
    if len(following) != len(starts):
        return None
    loops, seen = [], set()
    for first in starts:
        if first in seen:
            continue
        loop, vertex = [first], following[first]
        seen.add(first)
        while vertex != first:
            if vertex in seen or vertex not in following:
                return None
            loop.append(vertex)
            seen.add(vertex)
            vertex = following[vertex]
        loops.append(np.array(loop, dtype=np.int64))
    return loops


def capped_holes(vertices: np.ndarray, triangles: np.ndarray, twins: np.ndarray | None = None):
    """Caps that close a surface wound alike whose holes are all small, as a scan's are (the Stanford bunny's
    five, at its base, span at most a sixth of its size): a fan of triangles about each hole's centroid, each
    wound against its hole's edge. Returns (cap vertices (K, 3), cap triangles (C, 3) indexing `vertices`
    and then the cap vertices), or None: no hole, an edge of three faces, a pinched boundary, or a hole whose
    box spans more than CAP_LARGEST of the mesh's box diagonal (a cup's rim, a terrain's or a quad's edge).
    `twins`: the triangles' half_edge_twins, where the caller has them."""
    if twins is None:
        twins = half_edge_twins(np.ascontiguousarray(triangles, dtype=np.int64), vertices.shape[0])
    if (twins == -2).any() or not (twins == -1).any():
        return None
    loops = boundary_loops(triangles, twins)
    largest = CAP_LARGEST * np.linalg.norm(np.ptp(vertices, axis=0))
    if loops is None or any(np.linalg.norm(np.ptp(vertices[loop], axis=0)) > largest for loop in loops):
        return None
    centres = np.array([vertices[loop].mean(axis=0) for loop in loops])
    caps = [np.column_stack([np.roll(loop, -1), loop, np.full(loop.size, vertices.shape[0] + k)])
            for k, loop in enumerate(loops)]
    return centres, np.concatenate(caps)


def pseudo_normals(vertices, triangles, normals, twins=None):
    """Angle-weighted vertex normals and per-triangle edge normals (the sum of the two faces') of a closed
    mesh, whose half_edge_twins may be given. The angles are numpy's arccos, whose last bits numba's libm call
    would not give."""
    triangles = np.ascontiguousarray(triangles, dtype=np.int64)
    angles = np.arccos(np.clip(corner_cosines(vertices, triangles), -1.0, 1.0))
    twins = half_edge_twins(triangles, vertices.shape[0]) if twins is None else twins
    return pseudo_normal_sums(triangles, normals, angles, twins, vertices.shape[0])
