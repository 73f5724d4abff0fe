"""xpbd and implicit: same model and step shape as verlet, converge to the same motion, stay bounded far past
the explicit limit, and show their known failures (implicit damps, xpbd with few substeps is soft)."""
import math

import numpy as np
import pytest

from sim import SimulationDiverged, Simulator, build_model
from sim.energy import total_energy
from sim.integrators import INTEGRATORS, make_integrator
from sim.stability import critical_step


def final_positions(scene, integrator, substeps, frames, **options):
    simulator = Simulator(build_model(scene, substeps), integrator, stretch_limit=False, **options)
    for _ in simulator.frames(frames):
        pass
    return simulator


def test_registry():
    assert set(INTEGRATORS) == {"verlet", "xpbd", "implicit"}


def test_an_unknown_integrator_is_refused(pinned_grid):
    with pytest.raises(ValueError, match="unknown integrator"):
        make_integrator("rk4", build_model(pinned_grid(4, 5e3)))


@pytest.mark.parametrize("integrator", ["xpbd", "implicit"])
def test_converges_to_the_verlet_motion(integrator, pinned_grid):
    scene = pinned_grid(8, 5e3)
    reference = final_positions(scene, "verlet", 120, 28).state.positions
    coarse = final_positions(scene, integrator, 30, 28).state.positions
    fine = final_positions(scene, integrator, 120, 28).state.positions
    error_coarse = np.linalg.norm(coarse - reference, axis=1).max()
    error_fine = np.linalg.norm(fine - reference, axis=1).max()
    assert error_fine < 0.01  # metres on a 1 m cloth that fell ~0.4 m
    assert error_fine < 0.5 * error_coarse  # first order: four times the substeps, under half the error


@pytest.mark.parametrize("integrator", ["xpbd", "implicit"])
def test_bounded_at_100x_the_explicit_critical_step(integrator, at_step, pinned_grid):
    scene = pinned_grid(12, 5e5)
    dt = 100.0 * critical_step(build_model(scene))
    model = build_model(at_step(scene, dt))
    simulator = Simulator(model, integrator, stretch_limit=False)
    reach = []
    for frame in simulator.frames(60):  # 6 s at dt = 0.1 s
        assert np.isfinite(frame.positions).all()
        reach.append(np.linalg.norm(frame.positions - model.rest_positions, axis=1).max())
    if integrator == "implicit":  # it settles hanging from its pins: a free corner of the 1 m square cloth
        assert max(reach) < 1.05 * math.sqrt(2.0)  # swings from (x, 1, 1) to (x, 0, 0) at most, barely stretched
    else:  # one-sweep xpbd at this step is a bungee (its softness, tested below) that swings metres down; a
        # weight dropped from rest on a spring reaches at most twice its resting stretch (m g x = k x^2 / 2)
        assert max(reach) < 2.0 * np.mean(reach[30:])  # the late swings average around the resting stretch
    assert max(reach[30:]) <= 1.05 * max(reach[:30])  # and the swings shrink
    assert np.array_equal(simulator.state.positions[model.pinned], model.rest_positions[model.pinned])
    with pytest.raises(SimulationDiverged):  # where verlet, at the same step, does not survive
        for _ in Simulator(model, "verlet", stretch_limit=False).frames(60):
            pass


def test_implicit_loses_energy_as_the_step_grows(pinned_grid):
    scene = pinned_grid(10, 5e3, "cloth.damping=0")
    losses = []
    for substeps in (1, 4, 16):
        simulator = final_positions(scene, "implicit", substeps, 46)  # 0.5 s
        start = total_energy(simulator.model, type(simulator.state).at_rest(simulator.model))
        losses.append(start - total_energy(simulator.model, simulator.state))
    assert losses[0] > losses[1] > losses[2] > 0
    assert losses[0] > 4 * losses[2]
    verlet = final_positions(scene, "verlet", 16, 46)
    start = total_energy(verlet.model, type(verlet.state).at_rest(verlet.model))
    assert abs(start - total_energy(verlet.model, verlet.state)) < 0.25 * losses[2]  # the loss is the method's


def test_xpbd_with_few_substeps_is_softer(pinned_grid):
    scene = pinned_grid(10, 5e4)
    strains = []
    for substeps in (2, 8, 32):
        simulator = final_positions(scene, "xpbd", substeps, 46)
        strains.append(max(0.0, float(np.max(np.linalg.norm(
            simulator.state.positions[simulator.model.springs[:, 0]]
            - simulator.state.positions[simulator.model.springs[:, 1]], axis=1) / simulator.model.rest_lengths - 1))))
    springs = final_positions(scene, "verlet", 32, 46).state.positions
    m = build_model(scene)
    verlet_strain = np.max(np.linalg.norm(springs[m.springs[:, 0]] - springs[m.springs[:, 1]], axis=1)
                           / m.rest_lengths - 1)
    assert strains[0] > strains[1] > strains[2]
    assert strains[0] > 1.5 * verlet_strain


def largest_strain(simulator):
    m, x = simulator.model, simulator.state.positions
    return float(np.max(np.linalg.norm(x[m.springs[:, 0]] - x[m.springs[:, 1]], axis=1) / m.rest_lengths - 1))


@pytest.mark.parametrize("integrator", ["xpbd", "implicit"])
def test_pinned_stay_and_the_stretch_limit_acts(integrator, pinned_grid):
    scene = pinned_grid(8, 5e3)
    model = build_model(scene, 5)
    limited = Simulator(model, integrator)  # the stretch limit on, as clothsim simulate runs it
    free = Simulator(model, integrator, stretch_limit=False)
    for _ in range(200):
        limited.substep()
        free.substep()
    assert np.array_equal(limited.state.positions[model.pinned], model.rest_positions[model.pinned])
    assert limited.integrator.counters[0] > 0
    assert largest_strain(limited) < 0.12 < largest_strain(free)


def test_xpbd_more_sweeps_are_stiffer(pinned_grid):
    scene = pinned_grid(10, 5e4)
    one = largest_strain(final_positions(scene, "xpbd", 1, 46, iterations=1))
    many = largest_strain(final_positions(scene, "xpbd", 1, 46, iterations=20))
    assert one > 2 * many
