"""XPBD kernels (Macklin et al. 2016): springs as compliant distance constraints C = |x_a - x_b| - rest.

A substep predicts positions from the damped Verlet velocity plus gravity, then runs Gauss-Seidel sweeps over
the constraints. Compliance alpha = 1/k makes a converged solve the same Hooke spring the other integrators
see; scaling it by 1/dt^2 keeps that stiffness independent of the step and of the sweep count once the
solve converges. One sweep per substep does not converge it, which is why few substeps make XPBD softer.
"""
import numpy as np
from numba import njit


@njit(cache=True)
def predict(x, x_last, pinned, gravity, keep, dt, x_out, x_last_out):
    """x_out = x + keep (x - x_last) + g dt^2 (the free flight of a damped Verlet step); pinned stay put.
    Serial: a few flops per mass, less than a parallel launch costs, and the sweep after it is serial anyway."""
    for i in range(x.shape[0]):
        for c in range(3):
            xc = x[i, c]
            x_last_out[i, c] = xc
            x_out[i, c] = xc if pinned[i] else xc + keep * (xc - x_last[i, c]) + gravity[c] * dt * dt


@njit(cache=True)
def project_springs(x, springs, rest, compliance, inverse_mass, dt, lambdas):
    """One Gauss-Seidel sweep in creation order: each constraint sees the ones before it (serial on purpose:
    Jacobi would need under-relaxation and converges slower). lambdas carries the multipliers between sweeps
    of one substep."""
    inv_dt2 = 1.0 / (dt * dt)
    for s in range(springs.shape[0]):
        a, b = springs[s, 0], springs[s, 1]
        wa, wb = inverse_mass[a], inverse_mass[b]
        if wa + wb == 0.0:
            continue
        dx = x[a, 0] - x[b, 0]
        dy = x[a, 1] - x[b, 1]
        dz = x[a, 2] - x[b, 2]
        length = np.sqrt(dx * dx + dy * dy + dz * dz)
        if length == 0.0:
            continue
        alpha = compliance[s] * inv_dt2
        delta = (rest[s] - length - alpha * lambdas[s]) / (wa + wb + alpha)
        lambdas[s] += delta
        scale = delta / length
        ux, uy, uz = dx * scale, dy * scale, dz * scale
        x[a, 0] += wa * ux
        x[a, 1] += wa * uy
        x[a, 2] += wa * uz
        x[b, 0] -= wb * ux
        x[b, 1] -= wb * uy
        x[b, 2] -= wb * uz
