"""Spheres, planes and self-collision with the reference's rules (issue: collisions)."""
from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from sim import Simulator, build_model
from sim.kernels.collisions import collide_objects
from sim.state import State

SURFACE_OFFSET = 1e-4  # the reference's plane.cpp: a crossing mass ends this far on the side it came from
PARTICLES = {"enable_structural": False, "enable_shearing": False, "enable_bending": False,
             "num_width_points": 4, "num_height_points": 4, "damping": 0.0}


def _collide(x, last, planes=np.zeros((0, 7)), spheres=np.zeros((0, 5)), pinned=None):
    x = np.array(x, dtype=float).reshape(-1, 3)
    last = np.array(last, dtype=float).reshape(-1, 3)
    pinned = np.zeros(len(x), dtype=bool) if pinned is None else pinned
    contacts = np.zeros(len(x), dtype=np.uint8)
    collide_objects(x, last, pinned, np.asarray(planes, float).reshape(-1, 7),
                    np.asarray(spheres, float).reshape(-1, 5), contacts)
    return x, contacts


def test_mass_inside_a_sphere_goes_to_its_surface():
    x, hit = _collide([[0.1, 0.2, 0.0]], [[0.1, 0.3, 0.0]], spheres=[[0, 0, 0, 0.5, 0.0]])
    assert hit[0] == 1
    assert np.linalg.norm(x[0]) == pytest.approx(0.5)
    assert np.allclose(x[0] / 0.5, np.array([0.1, 0.2, 0.0]) / np.linalg.norm([0.1, 0.2, 0.0]))


def test_sphere_friction_blends_toward_the_last_position():
    last = np.array([0.0, 0.6, 0.0])
    x, _ = _collide([[0.0, 0.4, 0.0]], [last], spheres=[[0, 0, 0, 0.5, 0.3]])
    tangent = np.array([0.0, 0.5, 0.0])
    assert np.allclose(x[0], last + 0.7 * (tangent - last))
    x, _ = _collide([[0.0, 0.4, 0.0]], [last], spheres=[[0, 0, 0, 0.5, 1.0]])
    assert np.array_equal(x[0], last)  # friction 1 pins a touching mass to its last position


def test_mass_outside_a_sphere_is_untouched():
    x, hit = _collide([[0.0, 0.6, 0.0]], [[0.0, 0.7, 0.0]], spheres=[[0, 0, 0, 0.5, 0.0]])
    assert hit[0] == 0 and np.array_equal(x[0], [0.0, 0.6, 0.0])


def test_a_pinned_mass_inside_a_sphere_never_moves():
    x, hit = _collide([[0.0, 0.1, 0.0]], [[0.0, 0.1, 0.0]], spheres=[[0, 0, 0, 0.5, 0.0]], pinned=np.array([True]))
    assert hit[0] == 0 and np.array_equal(x[0], [0.0, 0.1, 0.0])


def test_plane_crossing_lands_just_on_the_side_it_came_from():
    plane = [[0, 0, 0, 0, 1, 0, 0.0]]
    x, hit = _collide([[0.2, -0.05, 0.3]], [[0.1, 0.02, 0.3]], planes=plane)
    assert hit[0] == 1 and np.allclose(x[0], [0.2, SURFACE_OFFSET, 0.3], rtol=0, atol=1e-12)
    x, _ = _collide([[0.2, 0.05, 0.3]], [[0.1, -0.02, 0.3]], planes=plane)  # from below: stays below
    assert np.allclose(x[0], [0.2, -SURFACE_OFFSET, 0.3], rtol=0, atol=1e-12)
    x, hit = _collide([[0.2, 0.05, 0.3]], [[0.1, 0.02, 0.3]], planes=plane)  # no crossing
    assert hit[0] == 0
    x, hit = _collide([[0.2, 0.0, 0.3]], [[0.1, 0.02, 0.3]], planes=plane)  # exactly on it is the positive side
    assert hit[0] == 0
    x, hit = _collide([[0.2, -0.01, 0.3]], [[0.1, 0.0, 0.3]], planes=plane)
    assert hit[0] == 1 and x[0, 1] == pytest.approx(SURFACE_OFFSET)


def test_plane_friction_one_keeps_the_last_position():
    x, _ = _collide([[0.2, -0.05, 0.3]], [[0.1, 0.02, 0.3]], planes=[[0, 0, 0, 0, 1, 0, 1.0]])
    assert np.array_equal(x[0], [0.1, 0.02, 0.3])


# make_scene is a plain function, the same for every example: safe to share across them
@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(normal=st.tuples(st.floats(-1, 1), st.floats(0.2, 1), st.floats(-1, 1)),
       offset=st.floats(-0.5, 0.5), friction=st.floats(0, 1), drop=st.floats(0.05, 1.0))
def test_a_dropped_mass_never_ends_a_substep_below_the_plane(normal, offset, friction, drop, make_scene):
    n = np.array(normal) / np.linalg.norm(normal)
    point = (offset * n).tolist()
    scene = make_scene(PARTICLES, {"self_collision": False},
                       plane={"point": point, "normal": n.tolist(), "friction": friction})
    model = build_model(scene)
    sim = Simulator(model, stretch_limit=False)
    # place the cloth `drop` above the plane along its normal, then let it fall
    start = model.rest_positions - ((model.rest_positions - point) @ n)[:, None] * n + drop * n
    sim.state = State(start.copy(), start.copy())
    for _ in range(1500):
        sim.substep()
        assert np.all((sim.state.positions - point) @ n >= 0.0)
    assert np.all((sim.state.positions - point) @ n < drop)  # and it did fall onto it


def test_planes_act_before_spheres():
    """A mass that crossed the floor into a sphere half sunk in it. Planes first: back onto the floor, then out
    of the sphere along the radius through that point. Spheres first would push it out along the radius
    through where it was, and the plane would then see no crossing: another point."""
    centre, r = np.array([0.0, -0.05, 0.0]), 0.1
    x, hit = _collide([[0.03, -0.02, 0.0]], [[0.03, 0.02, 0.0]], planes=[[0, 0, 0, 0, 1, 0, 0.0]],
                      spheres=[[*centre, r, 0.0]])
    on_floor = np.array([0.03, SURFACE_OFFSET, 0.0])
    planes_first = centre + r * (on_floor - centre) / np.linalg.norm(on_floor - centre)
    spheres_first = centre + r * np.array([0.03, 0.03, 0.0]) / np.linalg.norm([0.03, 0.03, 0.0])
    assert hit[0] == 1 and np.allclose(x[0], planes_first, rtol=0, atol=1e-12)
    assert np.linalg.norm(planes_first - spheres_first) > 0.01  # the order shows


def test_the_stretch_limit_acts_after_the_colliders(make_scene):
    """The reference's substep corrects collisions first, then stretch: a limit that pulls a mass into a
    sphere leaves it there. A row hanging 0.5 m below its pinned row (rest 0.1 m) is pulled back along each
    structural spring to 1.1 x 0.1 m from its pin, into small spheres placed there that it was far outside
    before. The row is 10 m wide, so the springs along it and to the neighbouring pins (3.3 m) stay within
    their 10 % while their masses move one after another."""
    from sim.corrections import Corrections
    h, cloth = 0.1, {**PARTICLES, "width": 10.0, "height": 0.1, "num_height_points": 2,
                     "pinned": [[x, 0] for x in range(4)]}
    pins = build_model(make_scene(cloth, {"self_collision": False})).rest_positions[:4]
    x = build_model(make_scene(cloth, {"self_collision": False})).rest_positions.copy()
    x[4:, 1] -= 0.5
    direction = (x[4:] - pins) / np.linalg.norm(x[4:] - pins, axis=1, keepdims=True)
    ends = pins + 1.1 * h * direction
    centres = ends + [0.005, 0.0, 0.0]
    model = build_model(make_scene(cloth, {"self_collision": False},
                                   sphere=[{"origin": list(c), "radius": 0.02, "friction": 0.0} for c in centres]))
    state = State(x.copy(), x.copy())
    Corrections(model).apply(state)
    assert np.allclose(state.positions[4:], ends, rtol=0, atol=1e-12)  # left inside, 5 mm from each centre
    assert np.allclose(np.linalg.norm(state.positions[4:] - centres, axis=1), 0.005)


def test_several_planes_and_spheres_all_act(make_scene):
    scene = make_scene(PARTICLES, {"self_collision": False},
                       plane=[{"point": [0, 0.5, 0], "normal": [0, 1, 0], "friction": 0.5},
                              {"point": [0, 0.0, 0], "normal": [0, 1, 0], "friction": 0.5}],
                       sphere=[{"origin": [0.0, 1.0, 0.0], "radius": 0.3, "friction": 0.0}])
    model = build_model(scene)
    assert model.planes.shape == (2, 7) and model.spheres.shape == (1, 5)
    sim = Simulator(model, stretch_limit=False)
    for frame in sim.frames(120):
        pass
    y = frame.positions[:, 1]
    assert np.all(y > 0.5 - 1e-9)  # the upper plane caught everyone
    corner = frame.positions[0]
    assert np.linalg.norm(corner - [0, 1, 0]) >= 0.3 - 1e-9  # the mass under the sphere is pushed out


@pytest.fixture
def settle(reference_scene):
    """settle(name, seconds, *overrides) -> (model, last frame) of a reference scene run for that long."""
    def run(name, seconds, *overrides):
        model = build_model(reference_scene(name, *overrides))
        sim = Simulator(model)
        for frame in sim.frames(int(seconds * 90) + 1):
            pass
        return model, frame
    return run


@pytest.mark.slow
def test_sphere_scene_drapes_over_the_sphere(settle):
    model, frame = settle("sphere", 1.5, "cloth.num_width_points=24", "cloth.num_height_points=24")
    origin, radius = model.spheres[0, :3], model.spheres[0, 3]
    d = np.linalg.norm(frame.positions - origin, axis=1)
    # the stretch limit acts after the collisions (the reference's order), so a mass can end a hair inside
    assert d.min() >= radius - 1e-3
    assert np.mean(d < radius + 0.02) > 0.15  # a good part of the cloth rests on the surface
    assert frame.positions[:, 1].min() < origin[1]  # the sides hang below the equator
    assert frame.stats["object_contacts"] > 0


@pytest.mark.slow
def test_plane_scene_lies_flat_on_the_plane(settle):
    model, frame = settle("plane", 1.5, "cloth.num_width_points=24", "cloth.num_height_points=24")
    y = frame.positions[:, 1]
    assert y.min() >= 0 and y.max() < 0.01
    assert frame.stats["kinetic_energy"] < 0.05


def _non_neighbour_min_distance(model, x, reach=2):
    nw = model.num_width_points
    iy, ix = np.divmod(np.arange(model.num_masses), nw)
    d = np.linalg.norm(x[:, None, :] - x[None, :, :], axis=2)
    grid = np.maximum(np.abs(ix[:, None] - ix[None, :]), np.abs(iy[:, None] - iy[None, :]))
    return d[grid > reach].min()


@pytest.mark.slow
@pytest.mark.parametrize("mode, bound", [("neighbours", 1.0), ("reference", 0.75)])
def test_self_collision_scene_folds_onto_the_plane_without_passing_through(mode, bound, settle):
    """At 30x30 the cloth folds and settles in 3 s. With "neighbours" (the full 27-box search) no two masses
    that are not grid neighbours end closer than the cloth thickness. The reference's own-box rule misses
    pairs across box edges (measured at 50x50 after 5 s: 0.0080 m apart against 0.0095), so it is held to
    the looser bound of one thickness less a quarter."""
    model, frame = settle("selfCollision", 3.0, "cloth.num_width_points=30", "cloth.num_height_points=30",
                          f'simulation.self_collision="{mode}"')
    x = frame.positions
    assert x[:, 1].min() >= 0 and x[:, 1].max() < 0.15  # on the plane, folded into a low pile
    assert np.ptp(x[:, 0]) < 1.2 and frame.stats["self_contacts"] > 0
    assert _non_neighbour_min_distance(model, x) > bound * model.thickness, mode


SMALL_FOLD = ("cloth.num_width_points=16", "cloth.num_height_points=16")


def test_self_collision_off_costs_nothing(reference_scene):
    off = build_model(reference_scene("selfCollision", *SMALL_FOLD, "simulation.self_collision=false"))
    assert Simulator(off).integrator.corrections.hash is None  # no hash memory, no hash work


def test_self_collision_off_changes_the_result(reference_scene):
    on = build_model(reference_scene("selfCollision", *SMALL_FOLD))
    off = build_model(reference_scene("selfCollision", *SMALL_FOLD, "simulation.self_collision=false"))
    a = [f.positions.copy() for f in Simulator(on).frames(90)][-1]
    b = [f.positions.copy() for f in Simulator(off).frames(90)][-1]
    assert not np.allclose(a, b)


def test_negative_positions_hash_by_floor(reference_scene):
    """Moving a crumpled cloth by a whole number of hash boxes, so that it straddles zero, gives the same
    self-collision step: box coordinates use floor, so boxes -1 and 0 stay apart (truncation would merge them)."""
    model = build_model(reference_scene("selfCollision", "cloth.num_width_points=12", "cloth.num_height_points=12",
                                        "simulation.gravity=[0, 0, 0]", "plane=[]",
                                        "cloth.thickness=0.04"))
    rng = np.random.default_rng(5)
    crumpled = rng.uniform(0.0, 1.6, size=(model.num_masses, 3)) * model.hash_box  # a pile two boxes wide
    results = []
    for shift in (np.zeros(3), -1.0 * model.hash_box):  # shifted, it spans boxes -1 and 0 on every axis
        sim = Simulator(model, stretch_limit=False)
        sim.state = State(crumpled + shift, crumpled + shift)
        sim.substep()
        results.append(sim.state.positions - shift)
        assert sim.integrator.counters[2] > 0
    assert np.allclose(results[0], results[1], atol=1e-12)
