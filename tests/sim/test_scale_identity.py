"""The fast paths of issue 24 give the bytes of plain implementations written here: the level-major own-box
pass and the bucket walk against a full-rebuild box list (the reference's own rule, mass by mass), the Provot
wavefront against the sequential pass, and whole 128² trajectories against substeps whose corrections are those
plain implementations."""
from __future__ import annotations

import numba
import numpy as np
import pytest
from numba import njit

from schemas.scene import load_scene, resize_overrides
from sim import Simulator, build_model
from sim.corrections import Corrections
from sim.kernels.constraint import MAX_STRETCH, limit_stretch, stretch_pass, stretch_pass_shared
from sim.kernels.self_collision import SelfCollisionArgs, hash_tables, self_collide


def full_rebuild_own_box(x, pinned, box, thickness, substeps):
    """The reference's rule the old way, in place: every box's list of masses rebuilt from scratch (in index
    order), then masses in index order, each summing its box's other masses in list order and moving at once.
    The closeness test is main's (d² below (2 thickness)² and not 0, then d below 2 thickness). Returns the
    number of masses moved."""
    cells = np.floor(x / box).astype(np.int64)  # the boxes before any move
    _, box_of = np.unique(cells, axis=0, return_inverse=True)
    box_of = box_of.ravel()
    members = np.argsort(box_of, kind="stable")  # by box, index order within one
    start = np.concatenate([[0], np.cumsum(np.bincount(box_of))])
    return _own_box_in_index_order(x, pinned, box_of, members, start, 2.0 * thickness, substeps)


@njit(cache=True)
def _own_box_in_index_order(x, pinned, box_of, members, start, min_dist, substeps):
    min_dist2 = min_dist * min_dist
    moved = 0
    for i in range(x.shape[0]):
        if pinned[i]:
            continue
        cx, cy, cz, count = 0.0, 0.0, 0.0, 0
        for e in range(start[box_of[i]], start[box_of[i] + 1]):
            j = members[e]
            if j == i:
                continue
            dx = x[i, 0] - x[j, 0]
            dy = x[i, 1] - x[j, 1]
            dz = x[i, 2] - x[j, 2]
            d2 = dx * dx + dy * dy + dz * dz
            if d2 >= min_dist2 or d2 == 0.0:
                continue
            d = np.sqrt(d2)
            if not d < min_dist:
                continue
            cx += dx / d * (min_dist - d)
            cy += dy / d * (min_dist - d)
            cz += dz / d * (min_dist - d)
            count += 1
        if count > 0:
            x[i, 0] = x[i, 0] + cx / count / substeps
            x[i, 1] = x[i, 1] + cy / count / substeps
            x[i, 2] = x[i, 2] + cz / count / substeps
            moved += 1
    return moved


@njit(parallel=True, cache=True)
def stretch_on_threads(x, pinned, tables, chunks):
    return stretch_pass_shared(x, pinned, tables, chunks)


def model_of(name, points, self_collision="true"):
    overrides = resize_overrides(name, points) if points else []
    scene, _ = load_scene(name, overrides + [f"simulation.self_collision={self_collision}"])
    return build_model(scene)


def squashed(model, seed, squash=0.3):
    """The cloth folded into less room, with noise: boxes of every mass count, and many pushes."""
    rng = np.random.default_rng(seed)
    x = model.rest_positions.copy()
    x[:, 1] += squash * np.sin(7.0 * x[:, 0]) * np.cos(5.0 * x[:, 2])
    return x * np.array([squash, 1.0, squash]) + rng.normal(0.0, 0.2 / model.num_width_points, x.shape)


@pytest.mark.parametrize("points, seed, squash, buckets", [(40, 0, 0.5, None), (70, 1, 1.0, None),
                                                           (70, 2, 0.3, None), (128, 3, 1.0, None), (70, 4, 0.5, 64)])
@pytest.mark.parametrize("levels", [True, False])
def test_own_box_layouts_equal_a_full_rebuild(points, seed, squash, buckets, levels):
    """Both layouts of the own-box pass, on clouds from flat (long groups of 9-mass boxes: the vectorised
    blocks) to squashed (few boxes of many masses: the narrow blocks), and with a table of 64 buckets that many
    boxes share (keys keep them apart)."""
    model = model_of("pinned2", points)
    x = squashed(model, seed, squash)
    want = x.copy()
    want_moved = full_rebuild_own_box(want, model.pinned, model.hash_box, model.thickness, float(model.substeps))
    tables = hash_tables(model.num_masses, buckets, levels=levels)
    args = SelfCollisionArgs(on=True, neighbours=False, box=model.hash_box, thickness=model.thickness,
                             substeps=float(model.substeps), tables=tables)
    got = x.copy()
    assert self_collide(got, model.pinned, args) == want_moved > model.num_masses // 20
    assert got.tobytes() == want.tobytes()


@pytest.mark.parametrize("points", [30, 160, 203])
@pytest.mark.parametrize("chunks", [2, 3])
def test_the_provot_wavefront_gives_the_sequential_bytes(points, chunks):
    model = model_of("pinned2", points, "false")
    tables = Corrections(model).stretch
    rng = np.random.default_rng(points)
    x = model.rest_positions * 1.2 + rng.normal(0.0, 0.3 / points, model.rest_positions.shape)  # over the limit
    want, got = x.copy(), x.copy()
    threads = numba.get_num_threads()
    numba.set_num_threads(numba.config.NUMBA_NUM_THREADS)  # every core, even in a test worker given one
    try:
        corrected = stretch_on_threads(got, model.pinned, tables, chunks)
    finally:
        numba.set_num_threads(threads)
    assert corrected == stretch_pass(want, model.pinned, tables) > model.num_masses
    assert got.tobytes() == want.tobytes()


class PlainCorrections:
    """The corrections in the reference's order from plain passes: the full-rebuild own-box pass, the objects
    (through a Corrections of the model without self-collision and stretch limit), then the stretch limit over
    the spring list in creation order."""

    def __init__(self, model, bare_model):
        self.model = model
        self.objects = Corrections(bare_model, stretch_limit=False)
        self.counters = self.objects.counters

    def apply(self, state):
        m = self.model
        full_rebuild_own_box(state.positions, m.pinned, m.hash_box, m.thickness, float(m.substeps))
        self.objects.apply(state)
        limit_stretch(state.positions, m.springs, m.rest_lengths, m.pinned, MAX_STRETCH)


@pytest.mark.slow
@pytest.mark.parametrize("name, points, frames", [("pinned2", 128, 3), ("selfCollision", 64, 30)])
def test_trajectories_equal_the_plain_passes(name, points, frames):
    """The default solver (threads as it picks them, the level layout, the wavefront) against substeps of the
    same forces whose corrections are the plain passes above: the same bytes, frame after frame."""
    model = model_of(name, points)
    fast = Simulator(model)
    plain = Simulator(model_of(name, points, "false"), parallel=False)
    plain.integrator.corrections = PlainCorrections(model, plain.model)
    threads = numba.get_num_threads()
    numba.set_num_threads(numba.config.NUMBA_NUM_THREADS)
    try:
        for _ in range(frames):
            fast.advance(model.substeps)
            for _ in range(model.substeps):  # one step at a time: corrections.apply, not the fused loop
                plain.substep()
            assert fast.state.positions.tobytes() == plain.state.positions.tobytes()
            assert fast.state.last_positions.tobytes() == plain.state.last_positions.tobytes()
    finally:
        numba.set_num_threads(threads)
    assert fast.integrator.counters[2] > 0  # self contacts happened
