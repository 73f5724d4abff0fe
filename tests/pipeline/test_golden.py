"""Golden logs guard the solver: every frame of a fresh run must match tests/golden/*.mcap, checked by the same
comparison as `clothsim compare` (pipeline.stages.compare.compare_logs): a fresh in-process run is written to a
temporary log and compared with the golden one.

Tolerance: 1e-5 m per vertex (positions are stored as float32, ~1e-7 m at this scale; the kernels use no
fast-math, so a correct solver reproduces them bit for bit on any x86-64 — the margin is for float32 storage
and libm differences elsewhere). Regenerate with `make golden` only for an intended physics change.
"""
from __future__ import annotations

import pytest

from pipeline.stages.compare import DEFAULT_TOLERANCE_M, compare_logs
from pipeline.stages.simulate import run_to_log
from schemas.log import LogWriter, open_log
from schemas.scene import builtin_scene_names, load_scene
from tests.make_golden import GOLDEN_FRAMES, reduced_overrides


def against_golden(golden_dir, tmp_path, name: str, *extra: str):
    """The comparison of a fresh run of the golden scene (with `extra` overrides) against its golden log."""
    golden = open_log(golden_dir / f"{name}.mcap")
    scene, _ = load_scene(name, reduced_overrides(name) + list(extra))
    path = tmp_path / f"{name}.mcap"
    with open(path, "wb") as stream:
        run_to_log(scene, golden.source, golden.frame_count, LogWriter(stream))
    return golden, compare_logs(golden, open_log(path), DEFAULT_TOLERANCE_M)


@pytest.mark.parametrize("name", builtin_scene_names())
def test_fresh_run_matches_the_golden_log(name, golden_dir, tmp_path):
    golden, comparison = against_golden(golden_dir, tmp_path, name)
    assert golden.frame_count == GOLDEN_FRAMES and golden.finalised
    assert comparison.scene_differences == [], \
        f"the golden log was made from another scene ({comparison.scene_differences}): run `make golden`"
    assert len(comparison.frames) == GOLDEN_FRAMES
    assert comparison.within, f"{name}: {comparison.verdict()} (intended? then `make golden`)"


@pytest.mark.parametrize("name", ["pinned2", "sphere"])
def test_golden_check_fails_when_the_physics_is_perturbed(name, golden_dir, tmp_path):
    _, comparison = against_golden(golden_dir, tmp_path, name, f"cloth.ks={5000 * 1.01}")
    assert not comparison.within
    assert comparison.verdict().startswith(f"frame {comparison.first_beyond.frame}, vertex ")
    assert comparison.scene_differences == [("cloth.ks", 5000.0, 5050.0)]  # and it says why
