"""Moving pins, moving colliders and wind (issue 23): the behaviour the issue states, against analytic values."""
from __future__ import annotations

import numpy as np
import pytest

from sim import Simulator, build_model
from sim.kernels.paths import path_pose, path_table, poses_at

FRAMES_PER_SEC = 90.0


def _run(scene, frames: int, integrator: str = "verlet"):
    return [f.positions.copy() for f in Simulator(build_model(scene), integrator).frames(frames)]


def _pose_matrix(table, q, t):
    out = np.empty(12)
    path_pose(table, q, t, out)
    return out[:9].reshape(3, 3), out[9:]


def test_path_is_linear_between_keyframes_held_outside_and_repeats():
    table = path_table([{"keyframes": [{"t": 1.0, "offset": [0, 0, 0]}, {"t": 3.0, "offset": [2, 4, 0],
                                                                            "rotation": [0, 0, 90]}],
                         "pivot": [1.0, 0.0, 0.0], "repeat": False},
                        {"keyframes": [{"t": 0.0}, {"t": 1.0, "offset": [1, 0, 0]}], "pivot": [0, 0, 0],
                         "repeat": True}])
    r, b = _pose_matrix(table, 0, 2.0)  # half way: offset [1, 2, 0], 45 degrees about z, about the pivot
    c = np.cos(np.pi / 4)
    assert np.allclose(r, [[c, -c, 0], [c, c, 0], [0, 0, 1]])
    assert np.allclose(r @ [2.0, 0.0, 0.0] + b, [1.0 + c, c, 0.0] + np.array([1.0, 2.0, 0.0]))
    assert np.allclose(r @ [1.0, 0.0, 0.0] + b, [2.0, 2.0, 0.0])  # the pivot only translates
    for t, offset in ((0.0, [0, 0, 0]), (-5.0, [0, 0, 0]), (3.0, [2, 4, 0]), (100.0, [2, 4, 0])):
        r, b = _pose_matrix(table, 0, t)
        assert np.allclose(r @ [1.0, 0.0, 0.0] + b, np.add([1.0, 0.0, 0.0], offset))
    assert np.allclose(_pose_matrix(table, 1, 2.25)[1], [0.25, 0, 0])  # repeat: 2.25 s is 0.25 s into the loop


def test_rotation_is_about_x_then_y_then_z():
    table = path_table([{"keyframes": [{"t": 0.0, "rotation": [90, 90, 0]}], "pivot": [0, 0, 0]}])
    r, _ = _pose_matrix(table, 0, 0.0)
    # x first turns +y onto +z, then y turns +z onto +x
    assert np.allclose(r @ [0, 1, 0], [1, 0, 0])


def test_still_motion_and_drag_zero_are_bit_identical_to_none(make_scene):
    base = dict(cloth={"pinned": [[0, 0], [7, 0]]}, sphere=[{"origin": [0.5, 0.4, 0.5], "radius": 0.3,
                                                            "friction": 0.3}],
                plane=[{"point": [0, 0.1, 0], "normal": [0, 1, 0], "friction": 0.5}])
    none = make_scene(**base)
    still = {"keyframes": [{"t": 0.0, "offset": [0, 0, 0], "rotation": [0, 0, 0]}, {"t": 1.0}]}
    zero = make_scene(cloth={"pinned": [[0, 0], [7, 0]], "pin_motion": [{"keyframes": still["keyframes"]}]},
                      simulation={"wind": {"velocity": [3.0, 0.0, 1.0], "drag": 0.0}},
                      sphere=[dict(base["sphere"][0], motion=still)], plane=[dict(base["plane"][0], motion=still)])
    for integrator in ("verlet", "xpbd", "implicit"):
        for a, b in zip(_run(none, 40, integrator), _run(zero, 40, integrator)):
            assert np.array_equal(a, b)


def test_rigidly_moved_pins_keep_their_distances_and_reach_the_keyframes(make_scene):
    pins = [[0, 0], [7, 0], [3, 0]]
    keys = [{"t": 0.0}, {"t": 0.2, "offset": [0.3, 0.1, -0.2], "rotation": [20, 40, 10]},
            {"t": 0.4, "offset": [0.6, 0.0, 0.1], "rotation": [0, 90, 0]}]
    scene = make_scene(cloth={"pinned": pins, "pin_motion": [{"keyframes": keys, "pivot": [0.2, 1.0, 0.0]}]})
    model = build_model(scene)
    index = [y * 8 + x for x, y in pins]
    rest = model.rest_positions[index]
    frames = _run(scene, 45)
    for frame, positions in enumerate(frames):
        moved = positions[index]
        assert np.abs(np.linalg.norm(moved[:, None] - moved[None], axis=2)
                      - np.linalg.norm(rest[:, None] - rest[None], axis=2)).max() < 1e-9
    for key in keys:
        frame = int(round(key["t"] * FRAMES_PER_SEC))
        r, b = _pose_matrix(model.paths, 0, key["t"])
        expected = rest @ r.T + b
        assert np.abs(frames[frame][index] - expected).max() < 1e-9
        assert np.allclose(r, _euler(key.get("rotation", [0, 0, 0])))
    # and the pins' velocity reaches the cloth: the free masses follow the pins
    assert frames[-1][~model.pinned].mean(0)[0] > model.rest_positions[~model.pinned].mean(0)[0] + 0.3


def _euler(degrees):
    ax, ay, az = np.radians(degrees)
    rx = np.array([[1, 0, 0], [0, np.cos(ax), -np.sin(ax)], [0, np.sin(ax), np.cos(ax)]])
    ry = np.array([[np.cos(ay), 0, np.sin(ay)], [0, 1, 0], [-np.sin(ay), 0, np.cos(ay)]])
    rz = np.array([[np.cos(az), -np.sin(az), 0], [np.sin(az), np.cos(az), 0], [0, 0, 1]])
    return rz @ ry @ rx


@pytest.mark.parametrize("collider", ["plane", "sphere"])
def test_a_moving_collider_with_friction_1_carries_the_cloth_at_its_speed(make_scene, collider):
    speed = 0.3  # m/s along x, from t = 0.3 s, when the cloth has landed
    motion = {"keyframes": [{"t": 0.3}, {"t": 10.3, "offset": [10 * speed, 0, 0]}]}
    if collider == "plane":
        objects = {"plane": [{"point": [0, 0.98, 0], "normal": [0, 1, 0], "friction": 1.0, "motion": motion}]}
    else:  # a big sphere: the cloth lies on its cap
        objects = {"sphere": [{"origin": [0.5, -4.03, 0.5], "radius": 5.0, "friction": 1.0, "motion": motion}]}
    scene = make_scene(cloth={"num_width_points": 10, "num_height_points": 10}, **objects,
                       simulation={"self_collision": False})
    frames = _run(scene, 136)  # 1.5 s
    centroid = np.array([f.mean(0) for f in frames])
    velocity = (centroid[-1] - centroid[-10]) * FRAMES_PER_SEC / 9
    assert velocity[0] == pytest.approx(speed, rel=0.02)
    assert abs(velocity[2]) < 0.02 * speed


def test_a_flag_in_wind_along_z_blows_downwind_and_turns_edge_on(make_scene):
    # vertical cloth over x (pole) and y, pinned along its x = 0 edge
    scene = make_scene(cloth={"orientation": 1, "num_width_points": 12, "num_height_points": 12, "density": 1.0,
                              "ks": 200.0, "pinned": [[0, j] for j in range(12)]},
                       simulation={"gravity": [0, -1.0, 0], "self_collision": False,
                                   "wind": {"velocity": [0, 0, 6.0], "drag": 1.0}})
    model = build_model(scene)
    frames = _run(scene, 271)  # 3 s
    last = frames[-1]
    assert last[~model.pinned, 2].mean() > 0.3  # downwind
    tri = model.triangles
    c = np.cross(last[tri[:, 1]] - last[tri[:, 0]], last[tri[:, 2]] - last[tri[:, 0]])
    normal = c.sum(0) / np.linalg.norm(c.sum(0))
    assert abs(normal[2]) < 0.2  # at rest it faces the wind (normal along z); in it, it streams along the wind


def test_a_sheet_falling_face_on_reaches_the_drag_formulas_terminal_speed(make_scene):
    # 3 x 3 masses: a finer sheet, flat and free, buckles and tumbles edge-on as real paper does (a 10 x 10 one
    # reaches 14.6 m/s by 6 s); this one stays face-on, bowed 0.13 m by its lighter-loaded rim
    density, drag, g = 0.5, 0.8, 9.8
    scene = make_scene(cloth={"num_width_points": 3, "num_height_points": 3, "density": density, "damping": 0.0},
                       simulation={"gravity": [0, -g, 0], "self_collision": False, "simulation_steps": 10,
                               "wind": {"velocity": [0, 0, 0], "drag": drag}})
    frames = _run(scene, 541)  # 6 s: ten time constants (density / drag = 0.625 s)
    fall = (frames[-2].mean(0)[1] - frames[-1].mean(0)[1]) * FRAMES_PER_SEC
    assert fall == pytest.approx(density * g / drag, rel=0.05)


def test_poses_at_is_the_kernel_pose():
    table = path_table([{"keyframes": [{"t": 0.0}, {"t": 1.0, "offset": [1, 2, 3], "rotation": [10, 20, 30]}],
                         "pivot": [0.5, 0.5, 0.5]}])
    out = np.empty(12)
    path_pose(table, 0, 0.4, out)
    assert np.array_equal(poses_at(table, 0.4)[0], out)


def test_the_wind_kernel_is_the_per_triangle_formula(make_scene):
    """The row-wise kernel against the formula written out per triangle in numpy, on a crumpled moving state."""
    from sim.kernels.wind import gust_factor, wind_args, wind_forces
    scene = make_scene(cloth={"num_width_points": 7, "num_height_points": 5})
    model = build_model(scene)
    rng = np.random.default_rng(1)
    x = model.rest_positions + rng.normal(scale=0.05, size=model.rest_positions.shape)
    x_last = x - rng.normal(scale=0.002, size=x.shape)
    spec = {"velocity": [1.0, -2.0, 3.0], "drag": 0.7, "gust": {"amplitude": 0.4, "period": 0.5, "seed": 2}}
    clock = np.array([123], dtype=np.int64)
    wind = wind_args(spec, 7, 5, model.dt, clock)
    wind_forces(x, x_last, wind)
    u = np.array(spec["velocity"]) * gust_factor(0.4, wind.periods, wind.phases, wind.weights, 123 * model.dt)
    expected = np.zeros_like(x)
    v = (x - x_last) / model.dt
    for a, b, c in model.triangles.astype(int):
        cross = np.cross(x[b] - x[a], x[c] - x[a])
        area, normal = np.linalg.norm(cross) / 2, cross / np.linalg.norm(cross)
        force = 0.7 * area * np.dot(u - v[[a, b, c]].mean(0), normal) * normal  # drag A ((u - v) . n) n
        expected[[a, b, c]] += force / 3
    assert np.allclose(wind.force.T, expected, rtol=1e-12, atol=1e-15)
