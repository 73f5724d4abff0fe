"""After the stretch limit, no mass is left through a mesh (sim.kernels.mesh_hold)."""
from __future__ import annotations

import numpy as np
import trimesh

from sim import build_model
from sim.corrections import Corrections
from sim.kernels.surface import SURFACE_OFFSET
from sim.state import State

TOP = 0.5  # the box's top face


def corrected(scene, meshes, positions, last=None):
    """The positions after one pass of the corrections, from `last` (default: at rest there, so that the mesh
    pass moves nothing)."""
    model = build_model(scene, None, meshes)
    state = State(positions.copy(), (positions if last is None else last).copy())
    Corrections(model).apply(state)
    return state.positions


def test_the_stretch_limit_does_not_pull_a_resting_mass_through_a_closed_mesh(make_scene):
    # 2 x 2 cloth, 1 m springs: the free mass 0 rests on a box's top; pinned mass 1, its structural neighbour,
    # hangs 1.2 m below it, beyond the 10 % the limit allows, so the limit pulls mass 0 down 0.1 m, into the box
    scene = make_scene(cloth={"num_width_points": 2, "num_height_points": 2, "pinned": [[1, 0], [0, 1], [1, 1]]},
                       simulation={"self_collision": False})
    scene = dict(scene, mesh=[{"file": "(arrays)", "friction": 0.3}])
    box = trimesh.creation.box(extents=[2.0, TOP, 2.0])
    mesh = (np.asarray(box.vertices) + [0.5, TOP / 2, 0.5], np.asarray(box.faces))
    start = np.array([[0.5, TOP + SURFACE_OFFSET, 0.5],  # free, on the top
                      [0.5, TOP + SURFACE_OFFSET - 1.2, 0.5],  # pinned: its spring 1.2 m long
                      [0.0, TOP + 0.1, 0.5], [1.0, TOP + 0.1, 0.6]])  # pinned: springs short of their rest
    without = corrected(dict(scene, mesh=[]), [], start)
    assert without[0, 1] < TOP - 0.05  # what the limit alone does: mass 0 inside the box
    held = corrected(scene, [mesh], start)
    assert held[0, 1] == TOP + SURFACE_OFFSET  # back on the top face, on the side it came from
    assert np.array_equal(held[1:], start[1:])  # the pinned masses stay
    assert np.allclose(held[0, [0, 2]], without[0, [0, 2]], atol=1e-12)  # only its depth is undone


def test_an_open_quad_holds_too_and_a_move_that_crosses_nothing_is_kept(make_scene):
    scene = make_scene(cloth={"num_width_points": 2, "num_height_points": 2, "pinned": [[1, 0], [0, 1], [1, 1]]},
                       simulation={"self_collision": False})
    scene = dict(scene, mesh=[{"file": "(arrays)", "friction": 0.0}])
    quad = (np.array([[-1.0, TOP, -1.0], [2.0, TOP, -1.0], [2.0, TOP, 2.0], [-1.0, TOP, 2.0]]),
            np.array([[0, 3, 2], [0, 2, 1]]))
    start = np.array([[0.5, TOP + 0.3, 0.5], [0.5, TOP + 0.3 - 1.2, 0.5], [0.0, TOP + 0.4, 0.5],
                      [1.0, TOP + 0.4, 0.6]])
    # the limit moves mass 0 down 0.1 m and it stays 0.2 m above the quad: nothing to hold
    assert np.array_equal(corrected(scene, [quad], start), corrected(dict(scene, mesh=[]), [], start))
    start[:2, 1] -= 0.25  # now that move ends 0.05 m under the quad: held above it
    assert corrected(scene, [quad], start)[0, 1] == TOP + SURFACE_OFFSET
