"""The explicit critical step is predicted from the model, verlet fails where predicted, failures are caught
and reported, and simulation_steps "auto" picks the fewest substeps that are stable and accurate enough."""
import math

import numpy as np
import pytest

from pipeline.cli.main import main
from schemas.log import open_log
from schemas.scene import load_scene
from sim import SimulationDiverged, Simulator, build_model
from sim.kernels.implicit import hessian_product, spring_forces_and_blocks
from sim.stability import (choose_substeps, critical_step, largest_stiffness_eigenvalue,
                           min_stable_substeps)



def test_prediction_is_the_largest_eigenvalue_of_the_stiffness(pinned_grid):
    model = build_model(pinned_grid(5, 3000.0))
    n = model.num_masses
    springs, rest, ks = model.active_springs()
    blocks = np.zeros((springs.shape[0], 6))
    spring_forces_and_blocks(model.rest_positions, springs, rest, ks, np.zeros((n, 3)), blocks)
    dense = np.zeros((3 * n, 3 * n))
    unit, column = np.zeros((n, 3)), np.zeros((n, 3))
    for k in range(3 * n):
        unit[:] = 0.0
        unit.flat[k] = 1.0
        hessian_product(unit, springs, blocks, column)
        dense[:, k] = column.ravel()
    free = np.repeat(~model.pinned, 3)
    exact = np.linalg.eigvalsh(dense[np.ix_(free, free)]).max() / model.mass
    assert largest_stiffness_eigenvalue(model) == pytest.approx(exact, rel=1e-3)
    assert critical_step(model) == pytest.approx(2.0 / math.sqrt(exact), rel=1e-3)


def test_critical_step_scales_as_one_over_root_ks(pinned_grid):
    soft, stiff = (critical_step(build_model(pinned_grid(12, ks))) for ks in (5e3, 5e5))
    assert soft / stiff == pytest.approx(10.0, rel=1e-3)


@pytest.mark.parametrize("fraction, diverges", [(0.8, False), (1.5, True)])
def test_verlet_fails_where_predicted(fraction, diverges, at_step, pinned_grid):
    scene = pinned_grid(16, 5e4, "cloth.damping=0")
    limit = critical_step(build_model(scene))
    simulator = Simulator(build_model(at_step(scene, fraction * limit)), "verlet", stretch_limit=False)
    if diverges:
        with pytest.raises(SimulationDiverged) as caught:
            for _ in simulator.frames(300):
                pass
        assert 0 < caught.value.frame < 300
    else:
        strains = [frame.stats["max_strain"] for frame in simulator.frames(300)]
        assert np.isfinite(simulator.state.positions).all()
        assert max(strains) < 0.5


def test_min_stable_substeps_of_verlet_keep_under_the_critical_step(pinned_grid):
    model = build_model(pinned_grid(16, 5e4))
    n = min_stable_substeps(model, "verlet")
    assert 1.0 / model.frames_per_sec / n <= 0.9 * critical_step(model) < 1.0 / model.frames_per_sec / (n - 1)


def test_min_stable_substeps_of_the_unconditionally_stable_is_one(pinned_grid):
    model = build_model(pinned_grid(16, 5e4))
    assert min_stable_substeps(model, "implicit") == min_stable_substeps(model, "xpbd") == 1


def test_divergence_through_the_cli_keeps_the_good_frames(tmp_path, capsys):
    out = tmp_path / "diverged.mcap"
    code = main(["simulate", "pinned2", "--duration", "1", "--out", str(out), "--quiet",
                 "--set", "cloth.num_width_points=16", "--set", "cloth.num_height_points=16",
                 "--set", "cloth.pinned=[[0,0],[15,0]]", "--set", "cloth.ks=50000",
                 "--set", "simulation.simulation_steps=1", "--set", "simulation.self_collision=false"])
    err = capsys.readouterr().err
    assert code == 3
    assert "diverged at frame" in err and "simulation_steps" in err and "Traceback" not in err
    log = open_log(out)
    assert log.run["status"] == "diverged"
    assert 1 < log.frame_count < 91
    assert f"frames 0..{log.frame_count - 1}" in err
    for frame in log.frames(0, log.frame_count, 1):
        assert np.isfinite(frame.positions).all() and np.isfinite(frame.normals).all()
    for stats in log.iter_stats(0, log.frame_count, 1):
        assert all(np.isfinite(v) for v in stats.values() if isinstance(v, float))


def test_auto_picks_the_fewest_stable_and_accurate_substeps(pinned_grid):
    scene = pinned_grid(10, 5e4)
    tolerance = 0.002
    choice = choose_substeps(scene, "verlet", tolerance, horizon=0.2, stretch_limit=False)
    floor = min_stable_substeps(build_model(scene), "verlet")
    assert choice.substeps >= floor
    assert choice.error_estimate <= tolerance
    assert choice.tried[-1] == (choice.substeps, choice.error_estimate)
    assert all(error is None or error > tolerance for _, error in choice.tried[:-1])
    assert "critical step" in choice.reason and f"{choice.substeps} substeps" in choice.reason


def test_auto_with_a_loose_tolerance_keeps_only_the_stability_bound(pinned_grid):
    scene = pinned_grid(10, 5e4)
    looser = choose_substeps(scene, "verlet", 0.5, horizon=0.2, stretch_limit=False)
    assert looser.substeps == min_stable_substeps(build_model(scene), "verlet")


def test_auto_for_implicit_has_no_step_limit(pinned_grid):
    implicit = choose_substeps(pinned_grid(10, 5e4), "implicit", 0.5, horizon=0.2, stretch_limit=False)
    assert implicit.substeps == 1 and "no step limit" in implicit.reason


def test_auto_through_the_cli(tmp_path, capsys):
    out = tmp_path / "auto.mcap"
    code = main(["simulate", "pinned2", "--frames", "10", "--out", str(out), "--quiet",
                 "--set", "cloth.num_width_points=8", "--set", "cloth.num_height_points=8",
                 "--set", "cloth.pinned=[[0,0],[7,0]]", "--set", "simulation.simulation_steps=auto"])
    captured = capsys.readouterr()
    assert code == 0
    log = open_log(out)
    picked = log.solver["substeps"]
    assert f"simulation_steps auto: {picked} substeps per frame for verlet" in captured.err
    assert "tolerance 1.00%" in log.solver["substeps_auto"]
    assert "chosen by auto" in captured.out


def test_damping_at_the_scenes_own_step_is_the_reference_percent():
    scene, _ = load_scene("pinned2")
    assert build_model(scene).damping == scene["cloth"]["damping"] / 100.0  # exactly the reference's


@pytest.mark.parametrize("substeps", [1, 7, 60, 200])
def test_damping_targets_one_continuous_rate(substeps):
    scene, _ = load_scene("pinned2")
    own, model = build_model(scene), build_model(scene, substeps)
    assert model.damping / model.dt == pytest.approx(own.damping / own.dt, rel=1e-12)


def test_auto_substeps_must_be_chosen_before_the_model_is_built():
    auto, _ = load_scene("pinned2", ["simulation.simulation_steps=auto"])
    with pytest.raises(ValueError, match="auto"):
        build_model(auto)


def test_auto_counts_the_damping_percent_at_the_references_30_substeps():
    scene, _ = load_scene("pinned2")
    auto, _ = load_scene("pinned2", ["simulation.simulation_steps=auto"])
    assert build_model(auto, 30).damping == build_model(scene).damping
