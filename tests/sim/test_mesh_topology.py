"""A mesh's shared vertices where its file leaves them unsaid: an STL's triangle soup and an OBJ split at its
texture seams are closed meshes, and drape as the indexed mesh does, bit for bit."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import trimesh

from schemas.meshes import read_mesh
from sim import Simulator, build_model
from sim.mesh_grid import build_mesh
from sim.mesh_topology import capped_holes, is_closed, merged_vertices, shared_vertices
from tests.sim.test_mesh_collisions import winding_numbers as brute_winding_numbers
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


def turned_faces(triangles, share: float, seed: int):
    """The triangles with about `share` of them wound the other way, and which."""
    turn = np.random.default_rng(seed).random(len(triangles)) < share
    out = triangles.copy()
    out[turn] = out[turn][:, [0, 2, 1]]
    return out, turn


def test_faces_wound_against_their_neighbours_are_turned_back(make_scene):
    vertices, triangles = bumpy_rock(subdivisions=3)
    wrong, turn = turned_faces(triangles, 0.1, seed=1)
    assert turn.any() and not is_closed(wrong)
    same_vertices, turned, closed = shared_vertices(vertices, wrong)
    assert closed and same_vertices is vertices and np.array_equal(turned, triangles)  # the majority's winding
    inverted, _ = turned_faces(triangles[:, [0, 2, 1]], 0.1, seed=2)  # mostly inward: stays mostly inward
    assert np.array_equal(shared_vertices(vertices, inverted)[1], triangles[:, [0, 2, 1]])
    soup_vertices = vertices[wrong].reshape(-1, 3)  # and as a soup: merged, then turned
    merged, merged_turned, closed = shared_vertices(soup_vertices, np.arange(soup_vertices.shape[0]).reshape(-1, 3))
    assert closed and np.array_equal(merged[merged_turned], vertices[triangles])  # each face as the rock has it
    scene = dict(make_scene(cloth={"num_width_points": 12, "num_height_points": 12},
                            simulation={"self_collision": False}), mesh=[{"file": "(arrays)", "friction": 0.3}])
    right, fixed = (Simulator(build_model(scene, None, [(vertices, faces)]), parallel=False)
                    for faces in (triangles, wrong))
    assert fixed.model.meshes[0].closed and np.array_equal(fixed.model.meshes[0].triangles, triangles)
    for _ in range(40):  # the cloth meets the rock at about frame 33
        right.advance(right.model.substeps)
        fixed.advance(fixed.model.substeps)
    assert right.state.positions.tobytes() == fixed.state.positions.tobytes()


def test_a_surface_that_cannot_be_closed_keeps_its_faces():
    vertices, triangles = bumpy_rock(subdivisions=2)
    wrong, _ = turned_faces(triangles, 0.1, seed=3)
    for faces in (wrong[1:],  # a hole: an edge with one face
                  np.vstack([wrong, wrong[:1, [0, 2, 1]]]),  # an edge with three faces
                  np.vstack([wrong, [[0, 0, 5]]])):  # a face with a repeated corner
        same_vertices, same, closed = shared_vertices(vertices, faces)
        assert not closed and same is faces and same_vertices is vertices


def test_merged_vertices_are_numpys_unique_rows_in_file_order():
    vertices, triangles = bumpy_rock(subdivisions=2)
    soup = vertices[triangles].reshape(-1, 3).copy()
    soup[::7, 0], soup[::11, 0], soup[::13, 1] = 0.0, -0.0, -0.0  # -0.0 and 0.0 are one position, as in numpy
    faces = np.arange(len(soup)).reshape(-1, 3)
    unique, first, inverse = np.unique(soup, axis=0, return_index=True, return_inverse=True)
    order = np.argsort(first, kind="stable")
    rank = np.empty_like(order)
    rank[order] = np.arange(order.size)
    merged, merged_faces = merged_vertices(soup, faces)
    assert merged.tobytes() == soup[first[order]].tobytes()
    assert np.array_equal(merged_faces, rank[inverse.reshape(-1)][faces])
    assert merged_vertices(vertices, triangles) is None  # no two vertices coincide


def holed_rock(faces_removed=(0, 300, 900)):
    """The rock with a few faces taken out, apart from each other: small holes, as a scan has them."""
    vertices, triangles = bumpy_rock(subdivisions=3)
    return vertices, np.delete(triangles, list(faces_removed), axis=0)


def test_a_scans_small_holes_are_capped_for_the_solver_only():
    vertices, holed = holed_rock()
    centres, caps = capped_holes(vertices, holed)
    assert centres.shape == (3, 3) and caps.shape == (9, 3) and is_closed(np.vstack([holed, caps]))
    mesh = build_mesh(vertices, holed, 0.3)
    assert mesh.closed and mesh.cap_vertices.shape == (3, 3) and mesh.num_solver_triangles == len(holed) + 9
    assert np.array_equal(mesh.vertices, vertices)  # the log, the render and the export get the file's mesh
    assert np.array_equal(mesh.triangles, holed)
    whole_vertices, whole = bumpy_rock(subdivisions=3)
    cup = whole[whole_vertices[whole].mean(axis=1)[:, 1] < 0.35]  # the rock's lower half: one wide opening
    quad = np.array([[0, 0, 0], [1, 0, 0], [1, 0, 1], [0, 0, 1.0]]), np.array([[0, 1, 2], [0, 2, 3]])
    for v, faces in ((whole_vertices, cup), quad):
        assert capped_holes(v, faces) is None and not build_mesh(v, faces, 0.3).closed


def test_masses_that_start_inside_a_holed_scan_are_pushed_out(make_scene):
    vertices, holed = holed_rock()
    vertices = vertices + [0.0, 0.7, 0.0]  # about the cloth's height, y = 1
    scene = dict(make_scene(cloth={"num_width_points": 12, "num_height_points": 12},
                            simulation={"self_collision": False}), mesh=[{"file": "(arrays)", "friction": 0.0}])
    frames = [f.positions.copy() for f in Simulator(build_model(scene, None, [(vertices, holed)])).frames(2)]
    assert (brute_winding_numbers(vertices, holed, frames[0]) > 0.5).any()  # they did start inside
    assert np.abs(brute_winding_numbers(vertices, holed, frames[1])).max() < 0.5
