"""How big a step each integrator can take, and how few substeps a scene needs.

Explicit Verlet on a linear spring system is stable while omega_max * dt < 2 (damping widens this a little),
omega_max^2 the largest eigenvalue of M^-1 K. K is the springs' stiffness at rest; its largest eigenvalue is
found by power iteration over the same matrix-free Hessian the implicit integrator uses, so the prediction
follows the model (stiffness, mass per point, which springs are on, what is pinned) with no formula to keep
in step. xpbd and implicit have no such limit on the springs; for them only the error tolerance counts.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from sim.kernels.implicit import hessian_product, spring_forces_and_blocks
from sim.model import build_model, prepare_meshes
from sim.simulator import SimulationDiverged, Simulator

EXPLICIT = {"verlet"}  # integrators bound by the critical step
ORDER = {"verlet": 2, "xpbd": 1, "implicit": 1}  # convergence order, for the Richardson error estimate
SAFETY = 0.9  # stay this fraction under the predicted critical step
MAX_AUTO_SUBSTEPS = 4096


def largest_stiffness_eigenvalue(model, iterations: int = 2000, rtol: float = 1e-7) -> float:
    """Largest eigenvalue of M^-1 K over the free masses (1/s^2), K the spring stiffness at rest."""
    free = ~model.pinned
    springs, rest, ks = model.active_springs()
    if not free.any() or springs.shape[0] == 0:
        return 0.0
    n = model.num_masses
    blocks = np.zeros((springs.shape[0], 6))
    spring_forces_and_blocks(model.rest_positions, springs, rest, ks, np.zeros((n, 3)), blocks)
    vector = np.random.default_rng(0).standard_normal((n, 3))
    vector[~free] = 0.0
    product = np.zeros_like(vector)
    estimate = 0.0
    for _ in range(iterations):
        vector /= np.linalg.norm(vector)
        hessian_product(vector, springs, blocks, product)
        product[~free] = 0.0
        product /= model.mass
        rayleigh = float((vector * product).sum())
        if abs(rayleigh - estimate) <= rtol * abs(rayleigh):
            estimate = rayleigh
            break
        estimate = rayleigh
        vector, product = product, vector
    return estimate


def critical_step(model) -> float:
    """Largest stable explicit step in seconds (inf when no spring acts)."""
    eigenvalue = largest_stiffness_eigenvalue(model)
    return math.inf if eigenvalue <= 0 else 2.0 / math.sqrt(eigenvalue)


def min_stable_substeps(model, integrator: str, safety: float = SAFETY) -> int:
    """Fewest substeps per frame with dt under safety x the critical step (1 for unconditionally stable)."""
    if integrator not in EXPLICIT:
        return 1
    limit = critical_step(model)
    if not math.isfinite(limit):
        return 1
    return max(1, math.ceil(1.0 / model.frames_per_sec / (safety * limit)))


@dataclass
class SubstepChoice:
    substeps: int
    reason: str
    critical_step: float  # seconds; inf for integrators it does not bind
    error_estimate: float  # fraction of the cloth's width
    tried: list = field(default_factory=list)  # (substeps, estimated error or None if it diverged)


def _final_positions(scene, substeps, integrator, frames, options, meshes=()) -> np.ndarray:
    simulator = Simulator(build_model(scene, substeps, meshes), integrator, **options)
    for _ in simulator.frames(frames):
        pass
    return simulator.state.positions.copy()


def choose_substeps(scene: dict, integrator: str, tolerance: float, horizon: float = 0.5,
                    max_substeps: int = MAX_AUTO_SUBSTEPS, meshes=(), **options) -> SubstepChoice:
    """Fewest substeps per frame that are stable for `integrator` and whose error after `horizon` seconds,
    estimated by comparing with twice the substeps (Richardson: e ~ |x_n - x_2n| 2^p / (2^p - 1)), stays under
    `tolerance` x cloth width. Doubles from the stability bound; the trials are short runs of the scene.
    meshes: the scene's mesh colliders (sim.prepare_meshes), built once for every trial."""
    meshes = prepare_meshes(scene, meshes)
    probe = build_model(scene, 1, meshes)
    start = min_stable_substeps(probe, integrator)
    limit = critical_step(probe) if integrator in EXPLICIT else math.inf
    frames = max(2, int(round(horizon * probe.frames_per_sec)) + 1)
    width = max(probe.width, probe.height)
    order = ORDER.get(integrator, 1)
    factor = 2.0 ** order / (2.0 ** order - 1.0)
    tried = []
    n, coarse = start, None
    while n <= max_substeps:
        try:
            if coarse is None:
                coarse = _final_positions(scene, n, integrator, frames, options, meshes)
            fine = _final_positions(scene, 2 * n, integrator, frames, options, meshes)
        except SimulationDiverged:  # the prediction is at rest; a deformed cloth can be stiffer
            tried.append((n, None))
            coarse, n = None, 2 * n
            continue
        error = float(np.sqrt(((coarse - fine) ** 2).sum(axis=1)).max()) / width * factor
        tried.append((n, error))
        if error <= tolerance:
            bound = (f"the explicit critical step {limit * 1e3:.3g} ms needs at least {start} substeps "
                     f"(dt under {SAFETY:g} of it)"
                     if math.isfinite(limit) else f"{integrator} has no step limit on the springs")
            return SubstepChoice(n, f"{bound}; {n} substeps keep the estimated error at {horizon:g} s to "
                                    f"{error:.2%} of the width (tolerance {tolerance:.2%})", limit, error, tried)
        coarse, n = fine, 2 * n
    raise ValueError(f"no substep count up to {max_substeps} keeps {integrator}'s error under {tolerance:.2%}")
