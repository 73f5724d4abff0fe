"""The build's per-triangle loops (sim.kernels.mesh_build) against the numpy expressions they replaced, byte for
byte, on a bumpy rock and on triangles made to hit the corner cases (-0.0 sums, a degenerate triangle, an
edge from a vertex to itself); the half-edge twins and the winding numbers against brute force."""
from __future__ import annotations

import numpy as np

from sim.kernels.mesh_build import half_edge_twins, winding_numbers
from sim.mesh_grid import build_mesh, spatial_order, triangle_table
from sim.mesh_topology import is_closed, pseudo_normals
from tests.sim.test_mesh_balls import bumpy_rock
from tests.sim.test_mesh_collisions import winding_numbers as brute_winding_numbers


def numpy_triangle_table(vertices, triangles):
    a, b, c = (vertices[triangles[:, k]] for k in range(3))
    e1, e2 = b - a, c - a
    normal = np.cross(e1, e2)
    length = np.linalg.norm(normal, axis=1)
    ok = length > 0.0
    normal[ok] /= length[ok, None]
    d00, d01, d11 = (e1 * e1).sum(1), (e1 * e2).sum(1), (e2 * e2).sum(1)
    den = d00 * d11 - d01 * d01
    inv = np.where(ok & (den > 0), 1.0 / np.where(den > 0, den, 1.0), 0.0)
    return np.column_stack([a, normal, e1, e2, d00, d01, d11, inv])


def numpy_pseudo_normals(vertices, triangles, normals):
    n = vertices.shape[0]
    weighted = []
    for k in range(3):
        p, q, r = (vertices[triangles[:, (k + j) % 3]] for j in range(3))
        u, v = q - p, r - p
        cos = (u * v).sum(1) / np.maximum(np.linalg.norm(u, axis=1) * np.linalg.norm(v, axis=1), 1e-300)
        weighted.append(normals * np.arccos(np.clip(cos, -1.0, 1.0))[:, None])
    corners, weighted = triangles.T.reshape(-1), np.concatenate(weighted)
    vertex = np.column_stack([np.bincount(corners, weights=weighted[:, c], minlength=n) for c in range(3)])
    edges = np.concatenate([triangles[:, [0, 1]], triangles[:, [1, 2]], triangles[:, [2, 0]]])
    key = np.minimum(edges[:, 0], edges[:, 1]) * n + np.maximum(edges[:, 0], edges[:, 1])
    _, inverse = np.unique(key, return_inverse=True)
    tiled = np.tile(normals, (3, 1))
    sums = np.column_stack([np.bincount(inverse, weights=tiled[:, c]) for c in range(3)])
    return vertex, sums[inverse].reshape(3, -1, 3).transpose(1, 0, 2).reshape(-1, 9)


def numpy_cell_spheres(vertices, triangles, cell_tris):
    corners = vertices[triangles]
    centre = corners.mean(axis=1)
    radius = np.linalg.norm(corners - centre[:, None], axis=2).max(axis=1) * (1.0 + 1e-6)
    radius32 = np.nextafter(radius.astype(np.float32), np.float32(np.inf))
    return np.column_stack([centre.astype(np.float32), radius32]).astype(np.float32)[cell_tris]


def numpy_cell_planes(tri, cell_tris):
    normal = tri[:, 3:6]
    offset = (normal * tri[:, 0:3]).sum(1)
    return np.column_stack([normal, offset]).astype(np.float32)[cell_tris]


def same_bytes(a, b) -> bool:
    return a.shape == b.shape and np.ascontiguousarray(a).tobytes() == np.ascontiguousarray(b).tobytes()


def awkward_triangles():
    """Axis-aligned right triangles (their edge products are all +-0.0, whose numpy sum is +0.0), one with
    every corner at one point and one with two corners at one point."""
    vertices = np.array([[0.0, 0.0, 0.0], [0.0, -0.5, 0.0], [-0.25, 0.0, -0.25], [1.0, 1.0, 1.0], [2.0, 0.0, 1.0]])
    triangles = np.array([[0, 1, 2], [1, 0, 2], [3, 3, 3], [3, 4, 4], [2, 4, 1]])
    return vertices, triangles


def test_the_tables_are_the_bytes_of_the_numpy_they_replaced():
    for vertices, triangles in (bumpy_rock(subdivisions=3), awkward_triangles()):
        table = triangle_table(vertices, triangles)
        assert same_bytes(table, numpy_triangle_table(vertices, triangles))
        order = spatial_order(vertices[triangles].mean(axis=1))
        assert np.array_equal(np.sort(order), np.arange(len(triangles)))
    vertices, triangles = bumpy_rock(subdivisions=3)
    far = int(np.argmax(np.linalg.norm(vertices - vertices[0], axis=1)))
    sliver = np.vstack([triangles, [[0, 0, far]]])  # still closed: its edges 0-0 and 0-far pair with themselves
    for faces in (triangles, sliver):
        assert is_closed(faces)
        normals = triangle_table(vertices, faces)[:, 3:6]
        for got, want in zip(pseudo_normals(vertices, faces, normals), numpy_pseudo_normals(vertices, faces, normals)):
            assert same_bytes(got, want)
    mesh = build_mesh(vertices, triangles, 0.3)
    assert same_bytes(mesh.cell_spheres, numpy_cell_spheres(mesh.vertices, mesh.sorted_triangles, mesh.cell_tris))
    assert same_bytes(mesh.cell_planes, numpy_cell_planes(mesh.tri, mesh.cell_tris))


def test_half_edge_twins_against_brute_force():
    vertices, triangles = bumpy_rock(subdivisions=2)
    open_mesh = triangles[1:]
    doubled = np.vstack([triangles, triangles[:1]])  # a face twice: its edges run one way twice
    loop = np.array([[0, 0, 1], [1, 0, 2]])  # an edge from a vertex to itself is its own twin
    for faces in (triangles, open_mesh, doubled, loop):
        twins = half_edge_twins(np.ascontiguousarray(faces), int(faces.max()) + 1)
        edges = [(faces[h // 3, h % 3], faces[h // 3, (h % 3 + 1) % 3]) for h in range(3 * len(faces))]
        for h, (a, b) in enumerate(edges):
            same_way = [g for g, e in enumerate(edges) if e == (a, b) and g != h]
            other_way = [g for g, e in enumerate(edges) if e == (b, a)]
            assert twins[h] == (-2 if same_way else other_way[0] if other_way else -1)
    assert is_closed(triangles) and not is_closed(open_mesh) and not is_closed(doubled)


def test_winding_numbers_tell_inside_from_outside():
    vertices, triangles = bumpy_rock(subdivisions=2)
    rng = np.random.default_rng(3)
    points = vertices.mean(0) + rng.uniform(-0.8, 0.8, (60, 3)) * np.ptp(vertices, 0)
    got, want = winding_numbers(vertices, triangles, points), brute_winding_numbers(vertices, triangles, points)
    assert np.allclose(got, want, atol=1e-9)
    assert (got > 0.5).any() and (got < 0.5).any()


def test_the_grid_keeps_within_its_budget_of_cells():
    """A grid takes at most CELLS_PER_TRIANGLE cells a triangle (at least MIN_CELL_BUDGET): its build passes over
    every cell, however few triangles there are. Two small triangles 50 m apart would want 2e11 cells of their
    mean edge."""
    from sim.mesh_grid import CELLS_PER_TRIANGLE, MIN_CELL_BUDGET
    small = np.array([[0.0, 0.0, 0.0], [0.01, 0.0, 0.0], [0.0, 0.0, 0.01]])
    vertices = np.vstack([small, small + [50.0, 1.0, 50.0]])
    triangles = np.array([[0, 1, 2], [3, 4, 5]])
    collider = build_mesh(vertices, triangles, 0.3)
    assert MIN_CELL_BUDGET // 2 < np.prod(collider.dims) <= max(MIN_CELL_BUDGET, CELLS_PER_TRIANGLE * 2)
