"""Mesh files of the less common kinds: a PLY of triangle strips, which trimesh reads as no faces."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from schemas.meshes import MeshFileError, read_mesh, strips_to_triangles


def write_strip_ply(path: Path, vertices, strips) -> Path:
    lines = ["ply", "format ascii 1.0", f"element vertex {len(vertices)}", "property float x", "property float y",
             "property float z", f"element tristrips {len(strips)}", "property list int int vertex_indices",
             "end_header"]
    lines += [" ".join(str(float(c)) for c in v) for v in vertices]
    lines += [" ".join(str(i) for i in [len(s), *s]) for s in strips]
    path.write_text("\n".join(lines) + "\n")
    return path


def test_a_strip_turns_every_second_triangle_and_restarts_at_minus_one():
    assert strips_to_triangles(np.array([0, 1, 2, 3, 4, -1, 5, 6, 7, 8])).tolist() == [
        [0, 1, 2], [2, 1, 3], [2, 3, 4], [5, 6, 7], [7, 6, 8]]
    # two pieces joined by a repeated vertex: the degenerate triangles are left out, the parity is kept
    assert strips_to_triangles(np.array([0, 1, 2, 2, 3, 4])).tolist() == [[0, 1, 2], [3, 2, 4]]
    assert strips_to_triangles(np.array([0, 1])).shape == (0, 3)


def test_a_ply_of_strips_reads_as_its_triangles_with_one_winding(tmp_path):
    """A 4 x 3 grid of vertices in the plane y = 0 as two strips (one element, a -1 between them, and one
    element each): every triangle of the grid once, every normal the same way."""
    vertices = [(i, 0.0, j) for j in range(3) for i in range(4)]
    rows = [[4 * (j + 1) + i if k == 0 else 4 * j + i for i in range(4) for k in range(2)] for j in range(2)]
    for strips in ([rows[0] + [-1] + rows[1]], rows):
        v, triangles = read_mesh(write_strip_ply(tmp_path / "grid.ply", vertices, strips))
        assert np.allclose(v, vertices) and triangles.shape == (12, 3)
        assert len({tuple(sorted(t)) for t in triangles.tolist()}) == 12
        normals = np.cross(v[triangles[:, 1]] - v[triangles[:, 0]], v[triangles[:, 2]] - v[triangles[:, 0]])
        assert (np.sign(normals[:, 1]) == np.sign(normals[0, 1])).all() and normals[0, 1] != 0.0


def test_a_ply_with_neither_faces_nor_strips_has_no_triangles(tmp_path):
    path = tmp_path / "points.ply"
    path.write_text("ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
                    "property float z\nend_header\n0 0 0\n1 0 0\n0 1 0\n")
    with pytest.raises(MeshFileError, match="has no triangles"):
        read_mesh(path)
