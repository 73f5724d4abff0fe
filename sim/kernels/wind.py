"""Wind: the force of the air on every cloth triangle, spread to its three vertices.

The normal-pressure ("viscous fluid") model of Provot 1995 (Deformation constraints in a mass-spring model to
describe rigid cloth behavior, Graphics Interface '95, sec. 3: F = C_v [n . (u_fluid - v)] n), taken per
triangle and scaled by its area, as the classic course cloth projects do:

    F_tri = drag * A * ((u(t) - v_tri) . n) n = drag * ((u(t) - v_tri) . c) c / (2 |c|),
    c = (x1 - x0) x (x2 - x0) (|c| = 2 A, n = c / |c|),   v_tri = the mean of its vertices' (x - x_last) / dt,

each vertex taking F_tri / 3. Only the air's flow across the cloth pushes it; flow along it does nothing.
`drag` (kg m^-2 s^-1) sets a flat sheet of areal density rho falling face-on in still air to the terminal
speed rho g / drag. The air's velocity is the scene's, scaled by gusts: u(t) = velocity (1 + a s(t)),
s(t) = sum_k w_k sin(2 pi t / T_k + phi_k) with sum_k w_k = 1 (so |s| <= 1), the periods T_k about the
gust period and the phases and weights drawn from the gust seed: smooth, and the same on every run.
"""
from typing import NamedTuple

import numpy as np
from numba import njit

GUST_WAVES = 3  # sines in a gust signal: enough not to look periodic, few enough to cost nothing


class WindArgs(NamedTuple):
    """What the wind reads, built once by wind_args; `on` False skips it (no wind, or drag 0)."""
    on: bool
    velocity: np.ndarray  # (3,) m/s, before gusts
    drag: float
    amplitude: float  # gust amplitude, a fraction of the velocity
    periods: np.ndarray  # (GUST_WAVES,) s
    phases: np.ndarray  # (GUST_WAVES,) rad
    weights: np.ndarray  # (GUST_WAVES,) summing to 1
    dt: float  # the substep: time = clock * dt
    clock: np.ndarray  # (1,) int64: substeps done, shared with the corrections, which count them
    triangles: np.ndarray  # (M, 3) int64
    force: np.ndarray  # (N, 3) scratch: the last wind force on every mass


def gust_waves(period: float, seed: int):
    """(periods, phases, weights) of the gust signal drawn from `seed`."""
    rng = np.random.default_rng(seed)
    periods = period * rng.uniform(0.6, 1.6, GUST_WAVES)
    phases = rng.uniform(0.0, 2.0 * np.pi, GUST_WAVES)
    weights = rng.uniform(0.5, 1.0, GUST_WAVES)
    return periods, phases, weights / weights.sum()


def wind_args(wind: dict | None, triangles, num_masses: int, dt: float, clock) -> WindArgs:
    """WindArgs of the scene's `simulation.wind` (None or drag 0: off, with placeholders of the same types)."""
    on = wind is not None and float(wind.get("drag", 0.0)) > 0.0
    gust = (wind or {}).get("gust") or {}
    periods, phases, weights = gust_waves(float(gust.get("period", 1.0)), int(gust.get("seed", 0)))
    return WindArgs(on=on, velocity=np.array((wind or {}).get("velocity", [0.0, 0.0, 0.0]), dtype=np.float64),
                    drag=float((wind or {}).get("drag", 0.0)), amplitude=float(gust.get("amplitude", 0.0)),
                    periods=periods, phases=phases, weights=weights, dt=float(dt), clock=clock,
                    triangles=np.ascontiguousarray(triangles, dtype=np.int64) if on else np.zeros((1, 3), np.int64),
                    force=np.zeros((num_masses if on else 1, 3)))


@njit(cache=True, error_model="numpy")
def gust_factor(amplitude, periods, phases, weights, t):
    """1 + a s(t): the factor gusts scale the velocity by at time t."""
    s = 0.0
    for k in range(periods.shape[0]):
        s += weights[k] * np.sin(2.0 * np.pi * t / periods[k] + phases[k])
    return 1.0 + amplitude * s


@njit(cache=True, error_model="numpy")
def wind_forces(x, x_last, wind):
    """wind.force = the wind's force on every mass of (x, x_last) at the clock's time. One thread: each
    triangle adds to three masses, and the pass is a few percent of a substep."""
    force, tri = wind.force, wind.triangles
    dt = wind.dt
    scale = gust_factor(wind.amplitude, wind.periods, wind.phases, wind.weights, wind.clock[0] * dt)
    ux, uy, uz = wind.velocity[0] * scale, wind.velocity[1] * scale, wind.velocity[2] * scale
    force[:] = 0.0
    inv3dt = 1.0 / (3.0 * dt)
    for m in range(tri.shape[0]):
        a, b, c = tri[m, 0], tri[m, 1], tri[m, 2]
        e1x, e1y, e1z = x[b, 0] - x[a, 0], x[b, 1] - x[a, 1], x[b, 2] - x[a, 2]
        e2x, e2y, e2z = x[c, 0] - x[a, 0], x[c, 1] - x[a, 1], x[c, 2] - x[a, 2]
        cx, cy, cz = e1y * e2z - e1z * e2y, e1z * e2x - e1x * e2z, e1x * e2y - e1y * e2x
        norm = np.sqrt(cx * cx + cy * cy + cz * cz)
        if norm == 0.0:
            continue
        # the air's velocity relative to the triangle's, whose velocity is its vertices' mean
        rx = ux - (x[a, 0] - x_last[a, 0] + x[b, 0] - x_last[b, 0] + x[c, 0] - x_last[c, 0]) * inv3dt
        ry = uy - (x[a, 1] - x_last[a, 1] + x[b, 1] - x_last[b, 1] + x[c, 1] - x_last[c, 1]) * inv3dt
        rz = uz - (x[a, 2] - x_last[a, 2] + x[b, 2] - x_last[b, 2] + x[c, 2] - x_last[c, 2]) * inv3dt
        f = wind.drag * (rx * cx + ry * cy + rz * cz) / (6.0 * norm)  # drag (r . c) c / (2 |c|), a third each
        fx, fy, fz = f * cx, f * cy, f * cz
        for v in (a, b, c):
            force[v, 0] += fx
            force[v, 1] += fy
            force[v, 2] += fz


@njit(cache=True, error_model="numpy")
def add_wind_step(x_out, pinned, force, scale):
    """x_out += force * scale on every free mass: the wind's part of an explicit step (scale = dt^2 / m)."""
    for i in range(x_out.shape[0]):
        if not pinned[i]:
            for c in range(3):
                x_out[i, c] += force[i, c] * scale
