"""Kernel-level equivalence: every fast kernel against a plain implementation written here."""
from __future__ import annotations

import numba
import numpy as np
import pytest

from schemas.scene import load_scene
from sim import Simulator, build_model
from sim.corrections import Corrections
from sim.kernels import springs
from sim.kernels.constraint import MAX_STRETCH
from sim.state import State


def make_model(nw=7, nh=5, orientation=1, self_collision="false", **cloth):
    overrides = [f"cloth.num_width_points={nw}", f"cloth.num_height_points={nh}", f"cloth.orientation={orientation}",
                 f"cloth.pinned=[[0, 0], [{nw - 1}, 0]]", f"simulation.self_collision={self_collision}"]
    overrides += [f"cloth.{key}={str(value).lower()}" for key, value in cloth.items()]
    scene, _ = load_scene("pinned2", overrides)
    return build_model(scene)


def perturbed(model, scale, seed=0):
    rng = np.random.default_rng(seed)
    return model.rest_positions + rng.normal(0.0, scale, model.rest_positions.shape)


def reference_forces(model, x):
    """The reference's loop: gravity, then every enabled spring in creation order, Hooke along the spring."""
    f = np.tile(model.mass * model.gravity, (model.num_masses, 1))
    for (a, b), rest, ks in zip(model.springs, model.rest_lengths, model.spring_ks):
        if ks == 0.0:
            continue
        d = x[a] - x[b]
        length = np.sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2])
        push = ks * (length - rest) / length * d
        f[a] -= push
        f[b] += push
    return f


def stencil_forces(model, x):
    nw, nh = model.num_width_points, model.num_height_points
    planes, springs_buf, _ = springs.scratch(nw, nh, 1)
    rest = springs.padded_rest(model.direction_rest, model.direction_ks)
    out = np.zeros((nh, 3, nw))
    springs.spring_forces(x, planes, rest, model.direction_ks, model.mass * model.gravity, springs_buf[0], out)
    return out.transpose(0, 2, 1).reshape(-1, 3)


@pytest.mark.parametrize("nw, nh", [(2, 2), (3, 4), (7, 5), (12, 9)])
@pytest.mark.parametrize("kinds", [{}, {"enable_shearing": False},
                                   {"enable_bending": False, "enable_structural": False}])
def test_stencil_forces_equal_the_per_spring_loop(nw, nh, kinds):
    model = make_model(nw, nh, **kinds)
    x = perturbed(model, 0.01)
    want = reference_forces(model, x)
    # each spring's force is the same expression; only the order of each mass's sum differs (rounding)
    np.testing.assert_allclose(stencil_forces(model, x), want, rtol=0, atol=1e-13 * np.abs(want).max())
    assert np.abs(want - model.mass * model.gravity).max() > 1e-3  # the springs are far from rest


@pytest.mark.parametrize("parallel", [False, True])
def test_fused_verlet_step_is_the_reference_update(parallel):
    model = make_model(9, 6, damping=0.7)
    x, x_last = perturbed(model, 0.01, 1), perturbed(model, 0.01, 2)
    integrator = Simulator(model, stretch_limit=False, parallel=parallel).integrator
    out = State(np.zeros_like(x), np.zeros_like(x))
    integrator.step(State(x.copy(), x_last.copy()), out, model.dt)
    keep, dt = 1.0 - model.damping, model.dt
    expected = x + keep * (x - x_last) + stencil_forces(model, x) / model.mass * dt * dt
    expected[model.pinned] = x[model.pinned]
    np.testing.assert_array_equal(out.positions, expected)
    np.testing.assert_array_equal(out.last_positions[~model.pinned], x[~model.pinned])
    np.testing.assert_array_equal(out.last_positions[model.pinned], x_last[model.pinned])


def test_serial_and_parallel_runs_agree_bit_for_bit():
    model = make_model(20, 20, orientation=0, self_collision="true")
    runs = []
    for parallel in (False, True):
        sim = Simulator(model, parallel=parallel, chunks=2 if parallel else None)
        for _ in range(60):
            sim.substep()
        runs.append(sim.state.positions.copy())
    np.testing.assert_array_equal(runs[0], runs[1])


def reference_stretch_limit(model, x):
    """The reference's sequential pass over every spring in creation order."""
    corrected = 0
    for (a, b), rest in zip(model.springs, model.rest_lengths):
        pa, pb = model.pinned[a], model.pinned[b]
        if pa and pb:
            continue
        d = x[a] - x[b]
        length = np.sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2])
        limit = MAX_STRETCH * rest
        if not length > limit:
            continue
        u = d / length
        excess = length - limit
        if pa:
            x[b] += u * excess
        elif pb:
            x[a] -= u * excess
        else:
            x[a] -= u * (0.5 * excess)
            x[b] += u * (0.5 * excess)
        corrected += 1
    return corrected


@pytest.mark.parametrize("seed", range(4))
def test_stretch_limit_equals_the_sequential_pass(seed):
    model = make_model(11, 8)
    x = perturbed(model, 0.02 * (seed + 1), seed)  # from a few to most springs over the limit
    expected = x.copy()
    want = reference_stretch_limit(model, expected)
    got = Corrections(model).limit_stretch(x)
    assert got == want > 0
    np.testing.assert_array_equal(x, expected)


def brute_self_collision(x, pinned, box, thickness, substeps, neighbours):
    """O(n^2): masses in index order, candidates in index order, each mass moves at once."""
    x = x.copy()
    cells = np.floor(x / box).astype(np.int64)  # boxes from the positions before any move
    min_dist = 2.0 * thickness
    moved = 0
    for i in range(len(x)):
        if pinned[i]:
            continue
        correction, count = np.zeros(3), 0
        for j in range(len(x)):
            near = np.abs(cells[j] - cells[i]).max() <= 1 if neighbours else (cells[j] == cells[i]).all()
            if j == i or not near:
                continue
            d = x[i] - x[j]
            dist = np.sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2])
            if dist == 0.0 or not dist < min_dist:
                continue
            correction += d / dist * (min_dist - dist)
            count += 1
        if count:
            x[i] += correction / count / substeps
            moved += 1
    return x, moved


def hash_self_collision(model, x):
    x = x.copy()
    return x, Corrections(model).self_collide(x)


def crumpled(model, seed):
    """A cloth squashed into a small volume, half of it below zero so negative boxes are exercised."""
    rng = np.random.default_rng(seed)
    return (model.rest_positions - 0.5) * 0.15 + rng.normal(0.0, 0.01, model.rest_positions.shape)


@pytest.mark.parametrize("mode", ["reference", "neighbours"])
@pytest.mark.parametrize("seed", range(3))
def test_hash_self_collision_matches_brute_force(mode, seed):
    model = make_model(12, 10, orientation=seed % 2, self_collision=mode)
    x = crumpled(model, seed)
    want, want_moved = brute_self_collision(x, model.pinned, model.hash_box, model.thickness, model.substeps,
                                            mode == "neighbours")
    got, got_moved = hash_self_collision(model, x)
    assert got_moved == want_moved > 10
    if mode == "reference":  # the same candidates in the same order
        np.testing.assert_array_equal(got, want)
    else:  # the hash visits the 27 boxes in its own order: the same sums up to rounding
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-13)


@pytest.mark.parametrize("mode", ["reference", "neighbours"])
@pytest.mark.parametrize("buckets", [1, 2, 8])
def test_boxes_sharing_a_bucket_stay_apart(mode, buckets):
    """With a table of 1-8 buckets most boxes share one: keys keep them apart, and the own-box pass, which walks
    bucket by bucket, still gives the reference's index-order result."""
    from sim.kernels.self_collision import SelfCollisionArgs, hash_tables, self_collide
    model = make_model(12, 10, self_collision=mode)
    x = crumpled(model, 7)
    box = model.hash_box / 4  # smaller boxes than the scene's: many boxes, few buckets
    want, want_moved = brute_self_collision(x, model.pinned, box, model.thickness, model.substeps,
                                            mode == "neighbours")
    h = hash_tables(model.num_masses, buckets)
    got = x.copy()
    moved = self_collide(got, model.pinned, SelfCollisionArgs(on=True, neighbours=mode == "neighbours", box=box,
                                                              thickness=model.thickness,
                                                              substeps=float(model.substeps), tables=h))
    assert len(np.unique(h.keys)) > 2 * buckets  # boxes do share buckets
    assert moved == want_moved > 10
    if mode == "reference":
        np.testing.assert_array_equal(got, want)
    else:
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-13)


@pytest.mark.parametrize("shift", [0.3, 0.5, 0.77])
def test_neighbours_mode_does_not_depend_on_where_box_edges_fall(shift):
    model = make_model(12, 10, self_collision="neighbours")
    x = crumpled(model, 5)
    offset = shift * model.hash_box
    base, moved = hash_self_collision(model, x)
    translated, moved_translated = hash_self_collision(model, x + offset)
    assert moved == moved_translated > 10
    np.testing.assert_allclose(translated - offset, base, rtol=0, atol=1e-12)


def test_reference_mode_does_depend_on_box_edges():
    """The control for the test above: the reference rule misses pairs across box edges."""
    model = make_model(12, 10, self_collision="reference")
    x = crumpled(model, 5)
    base, _ = hash_self_collision(model, x)
    shifted, _ = hash_self_collision(model, x + 0.5 * model.hash_box)
    assert np.abs(shifted - 0.5 * model.hash_box - base).max() > 1e-6


def test_hash_tables_are_reused():
    model = make_model(12, 10, self_collision="true")
    corrections = Corrections(model)
    before = [id(a) for a in corrections.hash]
    x = crumpled(model, 1)
    for _ in range(3):
        corrections.self_collide(x)
    assert [id(a) for a in corrections.hash] == before


@pytest.mark.parametrize("name", ["selfCollision", "sphere"])
@pytest.mark.parametrize("mode", ["true", "neighbours"])
@pytest.mark.parametrize("chunks", [None, 3])
def test_fused_substep_loop_equals_one_step_at_a_time(name, mode, chunks):
    """Simulator.advance runs a frame's substeps in one compiled call, on one thread or (chunks) in blocks of
    rows and shares of the hash's buckets on several: the same states and counters as one step at a time."""
    scene, _ = load_scene(name, ["cloth.num_width_points=14", "cloth.num_height_points=24", "cloth.pinned=[]",
                                 f"simulation.self_collision={mode}"])
    model = build_model(scene)
    options = {} if chunks is None else {"parallel": True, "chunks": chunks}
    fused, stepped = Simulator(model, **options), Simulator(model, parallel=False)
    assert fused.integrator.chunks == (chunks or 1)
    threads = numba.get_num_threads()
    numba.set_num_threads(numba.config.NUMBA_NUM_THREADS)  # every core, even in a test worker given one
    try:
        for _ in range(60):  # through first contact with the object
            fused.advance(model.substeps)
            for _ in range(model.substeps):
                stepped.substep()
            np.testing.assert_array_equal(fused.state.positions, stepped.state.positions)
            np.testing.assert_array_equal(fused.state.last_positions, stepped.state.last_positions)
            np.testing.assert_array_equal(fused.integrator.counters, stepped.integrator.counters)
    finally:
        numba.set_num_threads(threads)
    assert fused.integrator.counters[1] > 0  # object contacts happened
    if name == "selfCollision":
        assert fused.integrator.counters[2] > 0  # and self contacts


def test_the_table_pass_and_the_spring_list_pass_agree_with_the_reference():
    from sim.kernels.constraint import limit_stretch, stretch_pass
    model = make_model(11, 8)
    corrections = Corrections(model)
    x = perturbed(model, 0.03, 7)
    by_list, by_tables, expected = x.copy(), x.copy(), x.copy()
    want = reference_stretch_limit(model, expected)
    assert limit_stretch(by_list, model.springs, model.rest_lengths, model.pinned, MAX_STRETCH) == want
    assert stretch_pass(by_tables, model.pinned, corrections.stretch) == want
    np.testing.assert_array_equal(by_list, expected)
    np.testing.assert_array_equal(by_tables, expected)
