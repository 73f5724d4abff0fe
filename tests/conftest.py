"""Shared helpers: scenes built in code, the reference data beside the checkout, a CLI runner."""
from __future__ import annotations

import copy
import os
import subprocess
import sys
from pathlib import Path

import pytest

from schemas.scene import load_scene, validate_scene

REPO = Path(__file__).resolve().parent.parent
REFERENCE = REPO.parent / "shared" / "reference"
GOLDEN = Path(__file__).resolve().parent / "golden"


def make_scene(cloth: dict | None = None, simulation: dict | None = None, **extra) -> dict:
    """A validated scene: a 1 m horizontal cloth with the reference's material, overridden as given."""
    raw = {"cloth": {"width": 1.0, "height": 1.0, "num_width_points": 8, "num_height_points": 8,
                     "thickness": 0.0095, "orientation": 0, "enable_structural": True, "enable_shearing": True,
                     "enable_bending": True, "damping": 0.2, "density": 150.0, "ks": 5000.0}}
    raw["cloth"].update(cloth or {})
    if simulation:
        raw["simulation"] = dict(simulation)
    raw.update(copy.deepcopy(extra))
    return validate_scene(raw, "<test>")


def reference_scene(name: str, *overrides: str) -> dict:
    return load_scene(name, list(overrides))[0]


def run_cli(*args: str, timeout: float = 300, **kwargs) -> subprocess.CompletedProcess:
    """Run `clothsim ARGS` in a fresh interpreter, as a user would."""
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    return subprocess.run([sys.executable, "-m", "pipeline", *args], capture_output=True, text=True,
                          timeout=timeout, cwd=kwargs.pop("cwd", REPO), env=env, **kwargs)


@pytest.fixture
def reference_dir() -> Path:
    if not REFERENCE.is_dir():
        pytest.skip(f"reference data not found at {REFERENCE}")
    return REFERENCE


def pinned_grid(points: int, ks: float, *extra: str) -> dict:
    """pinned2 shrunk to points x points (its two pins on the new corners), at ks, self-collision off."""
    return reference_scene("pinned2", f"cloth.num_width_points={points}", f"cloth.num_height_points={points}",
                           f"cloth.pinned=[[0,0],[{points - 1},0]]", f"cloth.ks={ks}",
                           "simulation.self_collision=false", *extra)


def at_step(scene: dict, dt: float) -> dict:
    """The scene with one substep per frame of length dt."""
    out = dict(scene)
    out["simulation"] = dict(scene["simulation"], frames_per_sec=1.0 / dt, simulation_steps=1)
    return out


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
