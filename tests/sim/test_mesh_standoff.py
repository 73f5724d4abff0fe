"""A mass the mesh pass leaves nearer a triangle than float32 can resolve is logged on its own side
(sim.kernels.mesh_standoff)."""
from __future__ import annotations

import numpy as np

from sim.kernels.mesh_standoff import STANDOFF_ROUNDING
from tests.sim.test_mesh_hold import corrected

# a tilted open quad about (0.5, 0.6, 0.5), where float32 values lie 6e-8 apart: no axis-aligned luck
CENTRE = np.array([0.5, 0.6, 0.5])
QUAD = CENTRE + np.array([[-1.0, -0.3, -1.0], [1.0, 0.1, -1.0], [1.0, 0.3, 1.0], [-1.0, -0.1, 1.0]])
TRIANGLES = np.array([[0, 3, 2], [0, 2, 1]])


def _normal():
    n = np.cross(QUAD[3] - QUAD[0], QUAD[2] - QUAD[0])
    return n / np.linalg.norm(n)


def _scene(make_scene):
    scene = make_scene(cloth={"num_width_points": 2, "num_height_points": 2, "pinned": [[1, 0], [0, 1], [1, 1]]},
                       simulation={"self_collision": False})
    return dict(scene, mesh=[{"file": "(arrays)", "friction": 0.3}])


def _cloth_at(x):
    """The 2 x 2 cloth with its free mass 0 at x and the pinned three at their springs' rest lengths (1 m
    along x and z), so that the stretch limit moves nothing."""
    return np.array([x, x + [1.0, 0.0, 0.0], x + [0.0, 0.0, 1.0], x + [1.0, 0.0, 1.0]])


def _float32_side(point):
    """The side of the quad's first triangle that the float32 point lies on, from float32 corners."""
    a, b, c = (QUAD[k].astype(np.float32).astype(np.float64) for k in (0, 3, 2))
    return np.sign(np.dot(np.cross(b - a, c - a), point.astype(np.float32).astype(np.float64) - a))


def test_a_mass_a_nanometre_above_a_tilted_quad_is_moved_where_float32_keeps_it_above(make_scene):
    n = _normal()
    for u in np.linspace(0.05, 0.45, 41):  # the first point of the first triangle whose float32 rounding
        spot = QUAD[0] + u * (QUAD[3] - QUAD[0]) + 0.3 * (QUAD[2] - QUAD[0])  # puts a mass a nanometre above
        x = spot + 1e-9 * n  # it on the quad or under it
        if _float32_side(x) <= 0:
            break
    assert _float32_side(x) <= 0
    start = _cloth_at(x)  # arrived from 1 mm above without crossing: the pass has nothing to correct
    last = start.copy()
    last[0] = spot + 1e-3 * n
    got = corrected(_scene(make_scene), [(QUAD, TRIANGLES)], start, last)[0]
    height = np.dot(got - spot, n)
    far = np.abs(QUAD).max(axis=0)
    bound = STANDOFF_ROUNDING * float(np.dot(np.abs(n), np.abs(x) + far))
    assert 1e-9 < height <= 1.0000001 * bound and bound < 1e-6  # moved off, by less than a micrometre
    assert np.allclose(np.cross(got - x, n), 0.0, atol=1e-15)  # along the normal
    assert _float32_side(got) > 0


def test_a_mass_far_enough_from_the_quad_and_a_floor_at_zero_keep_their_bytes(make_scene):
    n = _normal()
    spot = CENTRE + np.array([0.2, 0.0, -0.3])
    spot = spot - np.dot(spot - QUAD[0], n) * n
    x = spot + 1e-5 * n
    start = _cloth_at(x)
    last = start.copy()
    last[0] = spot + 1e-3 * n
    assert np.array_equal(corrected(_scene(make_scene), [(QUAD, TRIANGLES)], start, last), start)
    # float32 resolves any height above a floor at y = 0: a mass 1e-12 m above it stays there
    floor = (np.array([[-2.0, 0.0, -2.0], [2.0, 0.0, -2.0], [2.0, 0.0, 2.0], [-2.0, 0.0, 2.0]]), TRIANGLES)
    start = _cloth_at(np.array([0.5, 1e-12, 0.5]))
    last = start.copy()
    last[0, 1] = 1e-3
    assert np.array_equal(corrected(_scene(make_scene), [floor], start, last), start)
