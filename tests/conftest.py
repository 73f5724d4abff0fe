"""Shared set-ups, as fixtures: scenes built in code, the reference data beside the checkout, a CLI runner.

Tests take these by name (`def test_x(make_scene, run_cli)`); nothing imports this file. They return constants
and functions, so they are session-scoped: a module-scoped fixture may use them too. The golden-data
tools (tests/make_golden.py, tests/make_golden_images.py, tests/warm.py) are ordinary modules."""
from __future__ import annotations

import copy
import os
import subprocess
import sys
from pathlib import Path

import pytest

from schemas.scene import load_scene, resize_overrides, validate_scene

REPO = Path(__file__).resolve().parent.parent
REFERENCE = REPO.parent / "shared" / "reference"
GOLDEN = Path(__file__).resolve().parent / "golden"
REFERENCE_DATA = Path(__file__).resolve().parent / "reference"  # committed excerpts of REFERENCE (see its README)


def _make_scene(cloth: dict | None = None, simulation: dict | None = None, **extra) -> dict:
    """A validated scene: a 1 m horizontal cloth with the reference's material, overridden as given."""
    raw = {"cloth": {"width": 1.0, "height": 1.0, "num_width_points": 8, "num_height_points": 8,
                     "thickness": 0.0095, "orientation": 0, "enable_structural": True, "enable_shearing": True,
                     "enable_bending": True, "damping": 0.2, "density": 150.0, "ks": 5000.0}}
    raw["cloth"].update(cloth or {})
    if simulation:
        raw["simulation"] = dict(simulation)
    raw.update(copy.deepcopy(extra))
    return validate_scene(raw, "<test>")


def _reference_scene(name: str, *overrides: str) -> dict:
    return load_scene(name, list(overrides))[0]


def _pinned_grid(points: int, ks: float, *extra: str) -> dict:
    """pinned2 shrunk to points x points (its two pins on the new corners), at ks, self-collision off."""
    return _reference_scene("pinned2", *resize_overrides("pinned2", points), f"cloth.ks={ks}",
                            "simulation.self_collision=false", *extra)


def _at_step(scene: dict, dt: float) -> dict:
    """The scene with one substep per frame of length dt."""
    out = dict(scene)
    out["simulation"] = dict(scene["simulation"], frames_per_sec=1.0 / dt, simulation_steps=1)
    return out


def _run_cli(*args: str, timeout: float = 300, **kwargs) -> subprocess.CompletedProcess:
    """Run `clothsim ARGS` in a fresh interpreter, as a user would."""
    env = {**os.environ, "PYTHONUNBUFFERED": "1", **kwargs.pop("env", {})}
    return subprocess.run([sys.executable, "-m", "pipeline", *args], capture_output=True, text=True,
                          timeout=timeout, cwd=kwargs.pop("cwd", REPO), env=env, **kwargs)


@pytest.fixture(scope="session")
def repo() -> Path:
    """The checkout's root (the CLI runs from here)."""
    return REPO


@pytest.fixture(scope="session")
def golden_dir() -> Path:
    """tests/golden: the golden logs (16x16, 75 frames) and images."""
    return GOLDEN


@pytest.fixture(scope="session")
def reference_data() -> Path:
    """tests/reference: the C++ trajectory's first frames and the reference scenes' hashes, committed."""
    return REFERENCE_DATA


@pytest.fixture(scope="session")
def reference_dir() -> Path:
    """../shared/reference: the original's scenes and the C++ trajectories (skips where it is absent)."""
    if not REFERENCE.is_dir():
        pytest.skip(f"reference data not found at {REFERENCE}")
    return REFERENCE


@pytest.fixture(scope="session")
def make_scene():
    """make_scene(cloth={...}, simulation={...}, sphere=...) -> a validated 8x8 test scene."""
    return _make_scene


@pytest.fixture(scope="session")
def reference_scene():
    """reference_scene("pinned2", "cloth.ks=500", ...) -> a built-in scene with --set overrides."""
    return _reference_scene


@pytest.fixture(scope="session")
def pinned_grid():
    """pinned_grid(points, ks, *overrides) -> pinned2 at points x points, self-collision off."""
    return _pinned_grid


@pytest.fixture(scope="session")
def at_step():
    """at_step(scene, dt) -> the scene with one substep per frame of length dt."""
    return _at_step


def _rechunked_copy(source: Path, target: Path, chunk_size: int = 16_000) -> Path:
    """The log at `source` written again to `target` in chunks of about `chunk_size` bytes (the same messages),
    so that damage or a cut can hit some frames only."""
    from schemas.log import LogWriter, open_log
    log = open_log(source)
    topo = log.topology
    with open(target, "wb") as stream, LogWriter(stream, chunk_size=chunk_size) as writer:
        writer.write_header(log.scene, log.solver, log.source, log.versions, topo.num_width_points,
                            topo.num_height_points, topo.triangles, topo.uvs, topo.pinned)
        for frame, stats in zip(log.frames(), log.iter_stats()):
            writer.write_frame(frame.frame, frame.sim_time, frame.positions, frame.normals, stats)
    return target


@pytest.fixture(scope="session")
def rechunked_copy():
    """rechunked_copy(source, target, chunk_size=16_000) -> target: a log rewritten in small chunks."""
    return _rechunked_copy


@pytest.fixture(scope="session")
def run_cli():
    """run_cli("simulate", "pinned2", ...) -> CompletedProcess of `clothsim ...` in a fresh interpreter."""
    return _run_cli


def pytest_configure(config):
    """Before xdist's workers start, compile the kernels once here (see tests/warm.py). In a worker, numba
    gets one thread: the workers already share the cores, and threads waiting on a busy core slow all of them
    (tests that want the threaded kernels ask for them with parallel=True)."""
    if hasattr(config, "workerinput"):
        import numba
        numba.set_num_threads(1)
    elif getattr(config.option, "numprocesses", None):
        from tests.warm import warm_kernels
        warm_kernels()
