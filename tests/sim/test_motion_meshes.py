"""Moving mesh colliders (issue 23 on issue 22's meshes): the rigid motion moves the query into the mesh's own
frame; the mesh's grid is built once and never changes."""
from __future__ import annotations

import numpy as np
import pytest
import trimesh

from sim import Simulator, build_model

FPS = 90.0
FLOOR_VERTICES = np.array([[-2.0, 0.0, -2.0], [2.0, 0.0, -2.0], [2.0, 0.0, 2.0], [-2.0, 0.0, 2.0]])
FLOOR_TRIANGLES = np.array([[0, 3, 2], [0, 2, 1]])  # wound so the floor faces +y


def _mesh_scene(scene: dict, friction: float, motion: dict) -> dict:
    return dict(scene, mesh=[{"file": "(arrays)", "friction": friction, "origin": [0.0, 0.0, 0.0],
                              "motion": motion}])


def _run(scene, meshes, frames):
    simulator = Simulator(build_model(scene, None, meshes))
    return [f.positions.copy() for f in simulator.frames(frames)], simulator


def test_a_box_moving_at_constant_velocity_with_friction_1_carries_the_cloth(make_scene):
    speed = 0.3  # m/s along x from t = 0.3 s, once the cloth has landed on the box's top (y = 0.98)
    box = trimesh.creation.box(extents=[1.6, 0.2, 1.6])
    vertices = np.asarray(box.vertices) + [0.5, 0.88, 0.5]
    motion = {"keyframes": [{"t": 0.3}, {"t": 10.3, "offset": [10 * speed, 0, 0]}]}
    scene = _mesh_scene(make_scene(cloth={"num_width_points": 10, "num_height_points": 10},
                                   simulation={"self_collision": False}), 1.0, motion)
    frames, simulator = _run(scene, [(vertices, np.asarray(box.faces))], 136)
    centroid = np.array([f.mean(0) for f in frames])
    velocity = (centroid[-1] - centroid[-10]) * FPS / 9
    assert velocity[0] == pytest.approx(speed, rel=0.02) and abs(velocity[2]) < 0.02 * speed
    assert frames[-1][:, 1].min() > 0.98  # on the top, not through it
    names, poses = simulator._frame(0, 0.0).collider_poses
    assert names == ["mesh[0]"] and np.allclose(poses[0, 9:], [(1.5 - 0.3) * speed, 0, 0])


def _floor_and_plane(make_scene, motion):
    base = make_scene(cloth={"num_width_points": 10, "num_height_points": 10},
                      simulation={"self_collision": False})
    plane = dict(base, plane=[{"point": [0.0, 0.8, 0.0], "normal": [0.0, 1.0, 0.0], "friction": 0.5,
                               "motion": dict(motion, pivot=[0.0, 0.0, 0.0])}])
    expected, _ = _run(plane, (), 91)
    got, simulator = _run(_mesh_scene(base, 0.5, motion), [(FLOOR_VERTICES + [0.0, 0.8, 0.0], FLOOR_TRIANGLES)], 91)
    return expected, got, simulator


def test_a_two_triangle_floor_sliding_along_itself_is_the_sliding_plane(make_scene):
    expected, got, _ = _floor_and_plane(make_scene, {"keyframes": [{"t": 0.0}, {"t": 1.0, "offset": [0.4, 0, 0.2]}]})
    assert max(float(np.abs(a - b).max()) for a, b in zip(expected, got)) < 1e-9
    assert expected[-1][:, 0].mean() > 0.5 + 0.1  # it carried the cloth


def test_a_rising_tilting_floor_holds_the_cloth_as_the_moving_plane_does(make_scene):
    """The floor's rule runs in its own frame, the plane's in the world: the same arithmetic up to round-off,
    which flips a contact decision now and then for a mass that sits at the surface, so the two runs agree to
    a few SURFACE_OFFSETs where they touch and, always, no mass goes through the moving floor."""
    from sim.kernels.paths import poses_at
    motion = {"keyframes": [{"t": 0.0}, {"t": 0.5, "offset": [0.0, 0.3, 0.0], "rotation": [0, 0, 10]},
                            {"t": 1.0, "offset": [0.0, 0.1, 0.0], "rotation": [5, 0, -5]}]}
    expected, got, simulator = _floor_and_plane(make_scene, motion)
    paths = simulator.model.paths
    for k, positions in enumerate(got):
        pose = poses_at(paths, simulator.model.dt * simulator.model.substeps * k)[0]
        local = (positions - pose[9:]) @ pose[:9].reshape(3, 3)  # R^T (p - b), row by row
        assert local[:, 1].min() > 0.8, k
    centroids = np.array([f.mean(0) for f in expected]), np.array([f.mean(0) for f in got])
    assert np.abs(centroids[0] - centroids[1]).max() < 0.01


def test_the_mesh_grid_is_never_rebuilt(make_scene):
    box = trimesh.creation.box(extents=[0.6, 0.3, 0.6])
    vertices = np.asarray(box.vertices) + [0.5, 0.7, 0.5]
    motion = {"keyframes": [{"t": 0.0}, {"t": 0.3, "offset": [0.0, 0.2, 0.0], "rotation": [0, 45, 0]}]}
    scene = _mesh_scene(make_scene(cloth={"num_width_points": 8, "num_height_points": 8}), 0.3, motion)
    simulator = Simulator(build_model(scene, None, [(vertices, np.asarray(box.faces))]))
    args = simulator.integrator.corrections.args.motion.meshes[0]
    before = {name: np.array(getattr(args, name)) for name in ("tri", "cell_start", "cell_tris", "cell_state", "lo")}
    list(simulator.frames(40))
    for name, value in before.items():
        assert np.array_equal(getattr(args, name), value), name
