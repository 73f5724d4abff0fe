"""A mesh's shared vertices where its file leaves them unsaid: an STL's triangle soup and an OBJ split at its
texture seams are closed meshes, and drape as the indexed mesh does, bit for bit."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import trimesh

from schemas.meshes import read_mesh
from sim import Simulator, build_model
from sim.mesh_topology import is_closed, shared_vertices
from tests.sim.test_mesh_balls import bumpy_rock


def test_a_closed_meshs_triangle_soup_drapes_as_the_mesh_itself(tmp_path, make_scene):
    vertices, triangles = bumpy_rock(subdivisions=3)
    vertices = vertices.astype(np.float32).astype(np.float64)  # an STL holds float32: the same numbers in both
    trimesh.Trimesh(vertices, triangles, process=False).export(str(tmp_path / "rock.stl"))
    soup = read_mesh(tmp_path / "rock.stl")
    assert soup[0].shape[0] == 3 * len(triangles) and not is_closed(soup[1])  # as the file has it
    scene = make_scene(cloth={"num_width_points": 16, "num_height_points": 16},
                       simulation={"self_collision": False})
    scene = dict(scene, mesh=[{"file": "(arrays)", "friction": 0.3}])
    models = [build_model(scene, None, [mesh]) for mesh in ((vertices, triangles), soup)]
    indexed, merged = (model.meshes[0] for model in models)
    assert merged.closed and merged.vertices.shape == indexed.vertices.shape
    assert np.array_equal(merged.tri, indexed.tri) and np.array_equal(merged.edge_normals, indexed.edge_normals)
    one, two = (Simulator(model, parallel=False) for model in models)
    contacts = 0
    for _ in range(45):  # the cloth meets the rock at about frame 33
        one.advance(one.model.substeps)
        two.advance(two.model.substeps)
        assert one.state.positions.tobytes() == two.state.positions.tobytes()
        contacts += one.integrator.counters[1]
    assert contacts > 0


def test_an_obj_split_at_its_texture_seams_is_closed(tmp_path):
    sphere = trimesh.creation.icosphere(subdivisions=2)
    lines = [f"v {float(x)!r} {float(y)!r} {float(z)!r}" for x, y, z in sphere.vertices]
    lines += [f"vt {k / 1000:.4f} 0.5" for k in range(3 * len(sphere.faces))]  # every corner a texcoord of its own
    lines += [f"f {a + 1}/{3 * k + 1} {b + 1}/{3 * k + 2} {c + 1}/{3 * k + 3}"
              for k, (a, b, c) in enumerate(sphere.faces)]
    (tmp_path / "seams.obj").write_text("\n".join(lines) + "\n")
    vertices, triangles = read_mesh(tmp_path / "seams.obj")
    assert vertices.shape[0] > len(sphere.vertices) and not is_closed(triangles)  # trimesh splits at the seams
    merged, merged_triangles, closed = shared_vertices(vertices, triangles)
    assert closed and np.array_equal(merged, sphere.vertices)  # the file's vertices, in its order
    assert np.array_equal(merged[merged_triangles], vertices[triangles])  # every triangle where it was


def test_an_open_soup_keeps_the_files_vertices():
    quad = np.array([[0, 0, 0], [1, 0, 0], [1, 0, 1], [0, 0, 0], [1, 0, 1], [0, 0, 1]], dtype=np.float64)
    triangles = np.arange(6).reshape(2, 3)
    vertices, same, closed = shared_vertices(quad, triangles)
    assert vertices is quad and same is triangles and not closed  # merged, it would still be open
