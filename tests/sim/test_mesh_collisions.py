"""Mesh colliders: the reference's plane rule on the triangles a mass's path crosses, the inside of a closed
mesh, and nothing through a zero-thickness triangle at any speed."""
from __future__ import annotations

import numpy as np
import pytest
import trimesh

from sim import Simulator, build_model

FLOOR_VERTICES = np.array([[-2.0, 0.0, -2.0], [2.0, 0.0, -2.0], [2.0, 0.0, 2.0], [-2.0, 0.0, 2.0]])
FLOOR_TRIANGLES = np.array([[0, 3, 2], [0, 2, 1]])  # wound so the floor faces +y


def with_meshes(scene: dict, *frictions: float, drop: str = "") -> dict:
    """The scene with its spheres or planes (named in drop) replaced by mesh entries of these frictions."""
    out = dict(scene, mesh=[{"file": "(arrays)", "friction": f} for f in frictions])
    if drop:
        out[drop] = []
    return out


def run(scene, meshes, frames):
    """Positions of every frame, and the object contacts summed over the run."""
    positions, contacts = [], 0
    for frame in Simulator(build_model(scene, None, meshes)).frames(frames):
        positions.append(frame.positions.copy())
        contacts += frame.stats["object_contacts"]
    return positions, contacts


def winding_numbers(vertices, triangles, points) -> np.ndarray:
    """Generalised winding number of each point: the solid angle the closed surface subtends over 4 pi (van
    Oosterom and Strackee): ~1 inside, ~0 outside."""
    out = np.zeros(len(points))
    for k, p in enumerate(points):
        a, b, c = (vertices[triangles[:, j]] - p for j in range(3))
        la, lb, lc = (np.linalg.norm(v, axis=1) for v in (a, b, c))
        det = np.einsum("ij,ij->i", a, np.cross(b, c))
        den = la * lb * lc + (a * b).sum(1) * lc + (b * c).sum(1) * la + (c * a).sum(1) * lb
        out[k] = np.arctan2(det, den).sum() / (2 * np.pi)
    return out


@pytest.mark.slow
def test_a_two_triangle_floor_is_the_plane_scene_for_three_seconds(reference_scene):
    plane = reference_scene("plane")
    frames = int(3 * plane["simulation"]["frames_per_sec"]) + 1
    expected, plane_contacts = run(plane, (), frames)
    got, mesh_contacts = run(with_meshes(plane, plane["plane"][0]["friction"], drop="plane"),
                         [(FLOOR_VERTICES, FLOOR_TRIANGLES)], frames)
    worst = max(float(np.abs(a - b).max()) for a, b in zip(expected, got))
    assert worst <= 1e-6
    assert expected[-1][:, 1].min() > 0  # the cloth did land on it
    assert mesh_contacts == plane_contacts > 0  # and its contacts are counted alike


@pytest.mark.slow
def test_a_fine_icosphere_holds_the_cloth_where_the_sphere_does(reference_scene):
    scene = reference_scene("sphere")
    ball = scene["sphere"][0]
    mesh = trimesh.creation.icosphere(subdivisions=4, radius=ball["radius"])
    frames = int(1.5 * scene["simulation"]["frames_per_sec"])
    sphere_run, _ = run(scene, (), frames)
    mesh_run, _ = run(with_meshes(scene, ball["friction"], drop="sphere"),
                      [(np.asarray(mesh.vertices) + ball["origin"], np.asarray(mesh.faces))], frames)
    top_sphere, top_mesh = sphere_run[-1][:, 1].max(), mesh_run[-1][:, 1].max()
    assert abs(top_mesh - top_sphere) <= 0.01 * ball["radius"]
    assert top_sphere < ball["origin"][1] + ball["radius"] + 0.01  # settled on it, not still falling


def test_a_cloth_at_ten_metres_a_second_does_not_pass_a_zero_thickness_quad(make_scene):
    # undamped and dropped 5.1 m, the cloth meets the quad at 10 m/s: 11 mm a substep at 10
    # substeps a frame, 100 times the surface offset, so only the path test stops it
    scene = make_scene(cloth={"num_width_points": 16, "num_height_points": 16, "damping": 0},
                       simulation={"simulation_steps": 10, "self_collision": False})
    height = 1.0 - 10.0 ** 2 / (2 * 9.8)
    quad = np.array([[-0.3, height, -0.3], [1.3, height, -0.3], [1.3, height, 1.3], [-0.3, height, 1.3]])
    frames, _ = run(with_meshes(scene, 0.5), [(quad, FLOOR_TRIANGLES)], 130)
    speed = max(float(-(b - a)[:, 1].max() * 90) for a, b in zip(frames[:-1], frames[1:]))
    assert speed > 9.5  # it did arrive that fast
    assert min(f[:, 1].min() for f in frames) > height  # every mass stays on the side it came from
    # and from below: a cloth thrown up into the quad stays under it
    below = make_scene(cloth={"num_width_points": 16, "num_height_points": 16, "damping": 0},
                       simulation={"simulation_steps": 10, "self_collision": False, "gravity": [0, 9.8, 0]})
    up = quad.copy()
    up[:, 1] = 1.0 + 10.0 ** 2 / (2 * 9.8)
    frames, _ = run(with_meshes(below, 0.5), [(up, FLOOR_TRIANGLES)], 130)
    assert max(float((b - a)[:, 1].max() * 90) for a, b in zip(frames[:-1], frames[1:])) > 9.5
    assert max(f[:, 1].max() for f in frames) < up[0, 1]


@pytest.mark.slow
def test_no_mass_is_inside_a_non_convex_closed_mesh_after_a_drape(make_scene):
    # a torus (non-convex: the hole) under a 24 x 24 cloth; the cloth sags into the hole and over the ring
    torus = trimesh.creation.torus(major_radius=0.3, minor_radius=0.1, major_sections=48, minor_sections=16)
    vertices = np.asarray(torus.vertices)[:, [0, 2, 1]] + [0.5, 0.5, 0.5]  # lying flat, axis along y
    faces = np.asarray(torus.faces)[:, [0, 2, 1]]  # the axis swap mirrors it: wind it outwards again
    scene = make_scene(cloth={"num_width_points": 24, "num_height_points": 24}, simulation={"self_collision": False})
    frames, contacts = run(with_meshes(scene, 0.3), [(vertices, faces)], 120)
    assert build_model(with_meshes(scene, 0.3), None, [(vertices, faces)]).meshes[0].closed
    for positions in frames[::10] + [frames[-1]]:
        assert np.abs(winding_numbers(vertices, faces, positions)).max() < 0.5
    hole = np.linalg.norm(frames[-1][:, [0, 2]] - 0.5, axis=1) < 0.1
    assert frames[-1][hole, 1].min() < 0.6 - 0.03  # it sagged into the hole, below the ring's top (y 0.6)
    assert contacts > 0


def test_masses_that_start_inside_a_closed_mesh_are_pushed_out(make_scene):
    box = trimesh.creation.box(extents=[0.6, 0.3, 0.6])
    vertices = np.asarray(box.vertices) + [0.5, 1.0, 0.5]  # around the middle of the cloth at y = 1
    scene = make_scene(cloth={"num_width_points": 12, "num_height_points": 12}, simulation={"self_collision": False})
    frames, _ = run(with_meshes(scene, 0.0), [(vertices, np.asarray(box.faces))], 2)
    assert (winding_numbers(vertices, np.asarray(box.faces), frames[0]) > 0.5).any()  # they did start inside
    assert np.abs(winding_numbers(vertices, np.asarray(box.faces), frames[1])).max() < 0.5


def test_meshes_are_built_in_the_scenes_order_and_counted_as_closed_or_open(make_scene):
    box = trimesh.creation.box()
    scene = with_meshes(make_scene(), 0.1, 0.9)
    model = build_model(scene, None, [(FLOOR_VERTICES, FLOOR_TRIANGLES), (np.asarray(box.vertices), box.faces)])
    assert [m.closed for m in model.meshes] == [False, True]
    assert [m.friction for m in model.meshes] == [0.1, 0.9]
    with pytest.raises(ValueError, match="1 were given"):
        build_model(scene, None, [(FLOOR_VERTICES, FLOOR_TRIANGLES)])
