"""The solver core against analytic cases and the reference's semantics (issue: solver core)."""
from __future__ import annotations

import numpy as np
import pytest

from sim import SelfCollision, Simulator, build_model
from sim.grid import BENDING, SHEARING, STRUCTURAL, grid_springs
from sim.kernels.diagnostics import max_strain
from sim.state import State

QUIET = {"self_collision": False}


def test_spring_counts_of_a_50x50_cloth(reference_scene):
    model = build_model(reference_scene("pinned2"))
    counts = np.bincount(model.spring_kinds, minlength=3)
    assert counts.tolist() == [4900, 4802, 4800]


def test_springs_are_created_per_mass_in_row_major_order():
    pairs, kinds = grid_springs(3, 3)
    # mass 4 is the centre (1, 1): left, above, upper-left, upper-right; it has no bending partner
    at4 = [(int(b), int(k)) for (a, b), k in zip(pairs, kinds) if a == 4]
    assert at4 == [(3, STRUCTURAL), (1, STRUCTURAL), (0, SHEARING), (2, SHEARING)]
    at8 = [(int(b), int(k)) for (a, b), k in zip(pairs, kinds) if a == 8]
    assert at8 == [(7, STRUCTURAL), (5, STRUCTURAL), (4, SHEARING), (6, BENDING), (2, BENDING)]
    assert np.all(np.diff(pairs[:, 0]) >= 0)


def test_grid_positions_horizontal(make_scene):
    h = build_model(make_scene({"num_width_points": 5, "num_height_points": 3, "width": 2.0, "height": 1.0}))
    assert np.allclose(h.rest_positions[:, 1], 1.0)
    assert np.allclose(h.rest_positions[7], [1.0, 1.0, 0.5])  # index y*nw + x = 1*5 + 2


def test_grid_positions_vertical_with_a_fixed_seed(make_scene):
    v = build_model(make_scene({"orientation": 1, "num_width_points": 20, "num_height_points": 20}))
    z = v.rest_positions[:, 2]
    assert np.all(np.abs(z) <= 1e-3) and z.std() > 1e-4
    assert np.allclose(v.rest_positions[21, :2], [1 / 19, 1 / 19])
    again = build_model(make_scene({"orientation": 1, "num_width_points": 20, "num_height_points": 20}))
    assert np.array_equal(again.rest_positions, v.rest_positions)  # a fixed seed repeats


@pytest.fixture
def material_model(make_scene):
    """A 2 x 0.5 m cloth of 4 x 5 masses, density 10, ks 100, at 60 frames of 10 substeps a second."""
    return build_model(make_scene({"width": 2.0, "height": 0.5, "density": 10.0, "ks": 100.0,
                                   "num_width_points": 4, "num_height_points": 5},
                                  {"frames_per_sec": 60, "simulation_steps": 10}))


def test_mass_is_the_cloth_mass_over_the_masses(material_model):
    assert material_model.mass == pytest.approx(2.0 * 0.5 * 10.0 / 4 / 5)


def test_timestep_is_one_over_fps_over_substeps(material_model):
    assert material_model.dt == 1.0 / 60 / 10


def test_bending_springs_get_a_fifth_of_ks(material_model):
    model = material_model
    ks = {k: set(model.spring_ks[model.spring_kinds == k]) for k in (STRUCTURAL, SHEARING, BENDING)}
    assert ks == {STRUCTURAL: {100.0}, SHEARING: {100.0}, BENDING: {20.0}}


def _run_substeps(sim, n, every=None):
    out = []
    for _ in range(n):
        sim.substep()
        if every is not None:
            out.append(every(sim.state))
    return out


def _zero_crossings(t, signal):
    s = signal - signal.mean()
    idx = np.flatnonzero((s[:-1] < 0) & (s[1:] >= 0))
    return t[idx] - s[idx] * (t[idx + 1] - t[idx]) / (s[idx + 1] - s[idx])


def test_pinned_spring_oscillates_with_the_analytic_period(make_scene):
    """A vertical 2x2 cloth, top row pinned, only structural springs, no damping: each bottom mass hangs on one
    vertical spring (the horizontal one stays at rest length by symmetry): period 2 pi sqrt(m / ks)."""
    ks, density = 100.0, 1.0
    scene = make_scene({"orientation": 1, "num_width_points": 2, "num_height_points": 2, "density": density,
                        "ks": ks, "damping": 0.0, "enable_shearing": False, "enable_bending": False,
                        "pinned": [[0, 1], [1, 1]]}, QUIET)
    model = build_model(scene)
    sim = Simulator(model)
    steps = 2700  # one second, about three periods
    y = np.array(_run_substeps(sim, steps, every=lambda s: s.positions[0, 1]))
    t = np.arange(1, steps + 1) * model.dt
    crossings = _zero_crossings(t, y)
    period = np.diff(crossings).mean()
    expected = 2 * np.pi * np.sqrt(model.mass / ks)
    assert period == pytest.approx(expected, rel=5e-3)
    assert max_strain(sim.state.positions, model.springs, model.rest_lengths) < 0.1  # the limit never acted
    assert sim.integrator.counters[0] == 0


def test_free_fall_follows_half_g_t_squared(make_scene):
    scene = make_scene({"damping": 0.0}, QUIET)
    model = build_model(scene)
    sim = Simulator(model)
    n = 2700
    _run_substeps(sim, n)
    drop = model.rest_positions[:, 1] - sim.state.positions[:, 1]
    # Verlet from rest: x_n = x_0 + g dt^2 n (n + 1) / 2 exactly; the continuous curve differs by O(1/n)
    assert np.allclose(drop, 9.8 * model.dt ** 2 * n * (n + 1) / 2, rtol=1e-9)
    assert np.allclose(drop, 0.5 * 9.8 * (n * model.dt) ** 2, rtol=1e-3)
    assert np.allclose(sim.state.positions[:, [0, 2]], model.rest_positions[:, [0, 2]])


def _energy(model, state):
    x, v = state.positions, (state.positions - state.last_positions) / model.dt
    kinetic = 0.5 * model.mass * np.sum(v * v)
    a, b = model.springs[:, 0], model.springs[:, 1]
    stretch = np.linalg.norm(x[a] - x[b], axis=1) - model.rest_lengths
    elastic = 0.5 * np.sum(model.spring_ks * stretch ** 2)
    potential = -model.mass * np.sum(x @ model.gravity)
    return kinetic + elastic + potential


def test_energy_stays_bounded_without_damping_or_constraint(make_scene):
    scene = make_scene({"damping": 0.0, "num_width_points": 6, "num_height_points": 6, "ks": 5000.0,
                        "pinned": [[0, 0], [5, 0]]}, {**QUIET, "gravity": [0, 0, 0]})
    model = build_model(scene)
    sim = Simulator(model)
    kick = np.zeros_like(sim.state.positions)
    kick[14, 1] = 1e-5  # give one mass a small velocity: the cloth rings, well inside the stretch limit
    sim.state.last_positions -= kick
    start = _energy(model, sim.state)
    energies = _run_substeps(sim, 2000, every=lambda s: _energy(model, s))
    swing = max(abs(e - start) for e in energies)
    assert sim.integrator.counters[0] == 0, "the stretch limit acted: pick a gentler case"
    assert start > 0 and swing < 0.05 * start, (start, swing)
    assert abs(np.mean(energies[-500:]) - np.mean(energies[:500])) < 0.02 * start


@pytest.fixture
def corner_pulled(make_scene):
    """(model, x): a 3x2 cloth pinned at mass 0, its far corner (mass 5) pulled away."""
    model = build_model(make_scene({"num_width_points": 3, "num_height_points": 2, "pinned": [[0, 0]]}, QUIET))
    x = model.rest_positions.copy()
    x[5] += [0.3, 0.2, -0.1]
    return model, x


def test_stretch_limit_corrects_a_spring_to_1_1_rest_split_half_and_half(corner_pulled):
    """Each correction leaves its own spring at exactly 1.1x rest; with one pass in creation order a later
    correction may re-stretch an earlier spring (the reference's behaviour), so the whole cloth stays close."""
    from sim.kernels.constraint import limit_stretch
    model, x = corner_pulled
    lone = np.array([[5, 4]])
    y = x.copy()
    assert limit_stretch(y, lone, model.rest_lengths[:1] * 0 + np.linalg.norm(x[5] - x[4]) / 1.5,
                         model.pinned, 1.1) == 1
    assert np.linalg.norm(y[5] - y[4]) == pytest.approx(1.1 * np.linalg.norm(x[5] - x[4]) / 1.5)
    assert np.allclose((y[5] + y[4]) / 2, (x[5] + x[4]) / 2)  # split half and half


def test_stretch_limit_gives_the_free_end_all_when_one_end_is_pinned(corner_pulled):
    from sim.kernels.constraint import limit_stretch
    model, x = corner_pulled
    z = x.copy()
    z[1] += [0.5, 0, 0]
    limit_stretch(z, np.array([[0, 1]]), np.array([0.5]), model.pinned, 1.1)
    assert np.array_equal(z[0], x[0]) and np.linalg.norm(z[1] - z[0]) == pytest.approx(0.55)


def test_stretch_limit_skips_a_spring_with_both_ends_pinned(corner_pulled):
    from sim.kernels.constraint import limit_stretch
    model, x = corner_pulled
    both = model.pinned.copy()
    both[1] = True
    w = x.copy()
    w[1] += [0.5, 0, 0]
    before = w.copy()
    assert limit_stretch(w, np.array([[0, 1]]), np.array([0.1]), both, 1.1) == 0 and np.array_equal(w, before)


def test_stretch_stays_near_the_limit_through_the_reference_run(reference_scene):
    model = build_model(reference_scene("pinned2"))
    sim = Simulator(model)
    worst = max(_run_substeps(sim, 900, every=lambda s: max_strain(s.positions, model.springs,
                                                                    model.rest_lengths)))
    assert 0.09 < worst < 0.15  # measured 0.132 over the first second: one sequential pass, as the reference
    assert worst < 0.5 * max_strain_without_limit(reference_scene)


def max_strain_without_limit(reference_scene) -> float:
    model = build_model(reference_scene("pinned2"))
    sim = Simulator(model, stretch_limit=False)
    return max(_run_substeps(sim, 900, every=lambda s: max_strain(s.positions, model.springs, model.rest_lengths)))


def test_pinned_masses_never_move(reference_scene):
    model = build_model(reference_scene("pinned4", "cloth.num_width_points=20", "cloth.num_height_points=20",
                                        "cloth.pinned=[[0, 0], [0, 19], [19, 0], [19, 19]]"))
    sim = Simulator(model)
    pins = model.pinned_indices
    for frame in sim.frames(60):
        assert np.array_equal(frame.positions[pins], model.rest_positions[pins])
    assert not np.allclose(sim.state.positions, model.rest_positions)


@pytest.mark.parametrize("value, mode", [(True, SelfCollision.REFERENCE), ("reference", SelfCollision.REFERENCE),
                                         ("neighbours", SelfCollision.NEIGHBOURS), (False, SelfCollision.OFF)])
def test_self_collision_scene_values_become_the_enum(make_scene, value, mode):
    """The scene keeps true/false/"reference"/"neighbours"; the Model holds the enum, made once."""
    assert build_model(make_scene(simulation={"self_collision": value})).self_collision is mode


def test_self_collision_labels_are_the_names_a_log_records():
    assert [mode.label for mode in SelfCollision] == ["off", "reference", "neighbours"]


@pytest.mark.parametrize("value", ["maybe", 1, None])
def test_an_unknown_self_collision_value_is_refused(value):
    with pytest.raises(ValueError, match="self_collision"):
        SelfCollision.from_scene(value)


def test_a_disabled_kind_exerts_no_force(make_scene):
    rng = np.random.default_rng(1)
    base = {"damping": 0.0, "num_width_points": 6, "num_height_points": 6}
    off = build_model(make_scene({**base, "enable_structural": False, "enable_shearing": False,
                                  "enable_bending": False}, QUIET))
    on = build_model(make_scene(base, QUIET))
    jitter = rng.uniform(-1e-4, 1e-4, size=off.rest_positions.shape)
    results = []
    for model in (off, on):
        sim = Simulator(model, stretch_limit=False)
        sim.state = State(model.rest_positions + jitter, model.rest_positions + jitter)
        _run_substeps(sim, 100)
        results.append(sim.state.positions - (model.rest_positions + jitter))
    fall = 9.8 * off.dt ** 2 * 100 * 101 / 2
    assert np.allclose(results[0], [0, -fall, 0], atol=1e-12)  # pure free fall
    assert not np.allclose(results[1], [0, -fall, 0], atol=1e-7)  # the springs act


def test_a_disabled_kind_is_still_limited(make_scene):
    """The reference's Provot pass runs over every spring it built, whatever the enable flags (they gate only
    the forces). With no kind enabled, a row hanging from a pinned row falls freely until its structural
    springs reach 1.1x rest; then the pass hands each free end the whole excess every substep, so it ends
    each frame exactly 1.1x rest from its pin. The row falls as one (its own springs keep their length) and
    its shearing springs stay under their limit (sqrt(w^2 + (1.1 h)^2) < 1.1 sqrt(w^2 + h^2)): no other
    spring corrects it."""
    width, height = 1.0, 0.1
    model = build_model(make_scene({"width": width, "height": height, "num_width_points": 4,
                                    "num_height_points": 2, "damping": 0.0, "enable_structural": False,
                                    "enable_shearing": False, "enable_bending": False,
                                    "pinned": [[x, 0] for x in range(4)]}, QUIET))
    assert model.enabled_kinds == () and not model.spring_ks.any()
    sim = Simulator(model)
    for frame in sim.frames(46):  # 0.5 s: free fall alone would drop 1.2 m
        pass
    hanging, pins = frame.positions[4:], frame.positions[:4]
    assert np.allclose(np.linalg.norm(hanging - pins, axis=1), 1.1 * height, rtol=1e-9, atol=0)
    assert (hanging[:, 1] < 1.0 - 0.5 * height).all()  # it swung down toward the pins' vertical
    assert np.allclose(hanging[:, 1], hanging[0, 1], rtol=0, atol=1e-12)  # the row falls as one
    free = Simulator(model, stretch_limit=False)  # the limit is what holds it: without it, free fall
    for frame in free.frames(46):
        pass
    assert (model.rest_positions[4:, 1] - frame.positions[4:, 1] > 1.0).all()


def test_only_one_kind_enabled_uses_only_its_springs(make_scene):
    scene = make_scene({"enable_structural": False, "enable_bending": False}, QUIET)
    model = build_model(scene)
    assert model.enabled_kinds == ("shearing",)
    assert set(model.spring_ks[model.spring_kinds == SHEARING]) == {5000.0}
    assert set(model.spring_ks[model.spring_kinds != SHEARING]) == {0.0}


def test_frames_are_the_state_every_substeps(reference_scene):
    model = build_model(reference_scene("pinned2", "simulation.self_collision=false"))
    a = Simulator(model)
    frames = [f.positions.copy() for f in a.frames(3)]
    assert np.array_equal(frames[0], model.rest_positions)
    b = Simulator(model)
    _run_substeps(b, 2 * model.substeps)
    assert np.array_equal(frames[2], b.state.positions)


def test_normals_face_up_on_a_flat_horizontal_cloth(make_scene):
    model = build_model(make_scene())
    frame = next(Simulator(model).frames(1))
    assert np.allclose(frame.normals, [0, 1, 0])


def test_normals_stay_unit_on_a_moving_cloth(reference_scene):
    sim = Simulator(build_model(reference_scene("pinned2")))
    for frame in sim.frames(30):
        pass
    assert np.allclose(np.linalg.norm(frame.normals, axis=1), 1.0)


def _cpp_frames(reference_data):
    """(frame numbers, positions) of the C++ reference run of pinned2 kept in tests/reference."""
    data = np.load(reference_data / "pinned2_frames.npz")
    return data["frames"], data["positions"]


def _frames_at(simulator, wanted):
    kept = {}
    for f in simulator.frames(int(wanted.max()) + 1):
        if f.index in wanted:
            kept[f.index] = f.positions.copy()
    return np.array([kept[i] for i in wanted])


def test_matches_the_cpp_reference_trajectory(reference_data, reference_scene):
    wanted, expected = _cpp_frames(reference_data)
    assert list(wanted[:11]) == list(range(11)) and wanted[-1] == 90  # ten frames, then one second
    got = _frames_at(Simulator(build_model(reference_scene("pinned2"))), wanted)
    error = np.linalg.norm(got - expected, axis=2).max(axis=1)
    assert error[0] < 1e-15  # the grid as built (one rounding of a coordinate)
    assert error[:11].max() < 1e-6, error[:11]
    assert error.max() < 1e-3, error.max()
    assert error.max() < 1e-8  # measured 4.4e-10: rounding alone


def test_matching_the_reference_is_not_an_accident(reference_data, reference_scene):
    """The same comparison with ks 1% off must fail by far: the check has teeth."""
    wanted, expected = _cpp_frames(reference_data)
    got = _frames_at(Simulator(build_model(reference_scene("pinned2", "cloth.ks=5050"))), wanted)
    assert np.linalg.norm(got - expected, axis=2).max() > 1e-4
