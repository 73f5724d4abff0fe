"""Golden logs guard the solver: every frame of a fresh run must match tests/golden/*.mcap.

Tolerance: 1e-5 m per vertex (positions are stored as float32, ~1e-7 m at this scale; the kernels use no
fast-math, so a correct solver reproduces them bit for bit on any x86-64 — the margin is for float32 storage
and libm differences elsewhere). Regenerate with `make golden` only for an intended physics change.
"""
from __future__ import annotations

import numpy as np
import pytest

from schemas.log import open_log
from schemas.scene import builtin_scene_names, load_scene
from sim import Simulator, build_model
from tests.make_golden import GOLDEN_FRAMES, reduced_overrides

TOLERANCE_M = 1e-5


def first_difference(golden_path, scene) -> str | None:
    """None if every frame matches; otherwise where the first difference is."""
    log = open_log(golden_path)
    frames = Simulator(build_model(scene)).frames(log.frame_count)
    for fresh, stored in zip(frames, log.frames()):
        error = np.linalg.norm(fresh.positions - stored.positions, axis=1)
        if error.max() > TOLERANCE_M:
            v = int(error.argmax())
            return (f"frame {fresh.index}, vertex {v} (x={v % log.topology.num_width_points}, "
                    f"y={v // log.topology.num_width_points}) is {error[v]:.3g} m off")
    return None


@pytest.mark.parametrize("name", builtin_scene_names())
def test_fresh_run_matches_the_golden_log(name, golden_dir):
    path = golden_dir / f"{name}.mcap"
    log = open_log(path)
    assert log.frame_count == GOLDEN_FRAMES and log.finalised
    scene, _ = load_scene(name, reduced_overrides(name))
    assert log.scene == scene, "the golden log was made from another scene: run `make golden`"
    difference = first_difference(path, scene)
    assert difference is None, f"{name}: {difference} (intended? then `make golden`)"


@pytest.mark.parametrize("name", ["pinned2", "sphere"])
def test_golden_check_fails_when_the_physics_is_perturbed(name, golden_dir):
    scene, _ = load_scene(name, reduced_overrides(name) + ["cloth.ks=" + str(5000 * 1.01)])
    difference = first_difference(golden_dir / f"{name}.mcap", scene)
    assert difference is not None and "frame" in difference and "vertex" in difference
