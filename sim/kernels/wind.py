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
    shape: tuple  # (nh, nw) of the cloth grid
    grid: np.ndarray  # (6, N) scratch: positions, then velocities / 3, as coordinate planes
    quads: np.ndarray  # (2, 3, (nh + 1) (nw + 1)) scratch: a third of each quad's two triangle forces, 0 margin
    rows: np.ndarray  # (3, nw) scratch: a row of triangles' crosses
    force: np.ndarray  # (3, N) scratch: the last wind force on every mass, a plane per coordinate


def gust_waves(period: float, seed: int):
    """(periods, phases, weights) of the gust signal drawn from `seed`."""
    rng = np.random.default_rng(seed)
    periods = period * rng.uniform(0.6, 1.6, GUST_WAVES)
    phases = rng.uniform(0.0, 2.0 * np.pi, GUST_WAVES)
    weights = rng.uniform(0.5, 1.0, GUST_WAVES)
    return periods, phases, weights / weights.sum()


def wind_args(wind: dict | None, nw: int, nh: int, dt: float, clock) -> WindArgs:
    """WindArgs of the scene's `simulation.wind` (None or drag 0: off, with placeholders of the same types)
    over the nw x nh cloth grid (sim.grid's two triangles a quad)."""
    on = wind is not None and float(wind.get("drag", 0.0)) > 0.0
    wind = wind or {}
    gust = wind.get("gust") or {}
    periods, phases, weights = gust_waves(float(gust.get("period", 1.0)), int(gust.get("seed", 0)))
    nw, nh = (nw, nh) if on else (1, 1)
    return WindArgs(on=on, velocity=np.array(wind.get("velocity", [0.0, 0.0, 0.0]), dtype=np.float64),
                    drag=float(wind.get("drag", 0.0)), amplitude=float(gust.get("amplitude", 0.0)),
                    periods=periods, phases=phases, weights=weights, dt=float(dt), clock=clock,
                    shape=(int(nh), int(nw)), grid=np.zeros((6, nh * nw)),
                    quads=np.zeros((2, 3, (nh + 1) * (nw + 1))), rows=np.zeros((3, nw)),
                    force=np.zeros((3, nw * nh)))


@njit(cache=True, error_model="numpy")
def gust_factor(amplitude, periods, phases, weights, t):
    """1 + a s(t): the factor gusts scale the velocity by at time t."""
    s = 0.0
    for k in range(periods.shape[0]):
        s += weights[k] * np.sin(2.0 * np.pi * t / periods[k] + phases[k])
    return 1.0 + amplitude * s


@njit(cache=True, error_model="numpy", inline="always")
def _cross_row(g, a, b, c, n, rows):
    """rows[0:3, i] = (c - a) x (b - a) (twice the area along the normal) of n triangles whose corners are the
    masses a + i, b + i, c + i of the planes g. Two arrays a loop, indexed straight: it vectorises."""
    for i in range(n):
        e1x, e1y, e1z = g[0, c + i] - g[0, a + i], g[1, c + i] - g[1, a + i], g[2, c + i] - g[2, a + i]
        e2x, e2y, e2z = g[0, b + i] - g[0, a + i], g[1, b + i] - g[1, a + i], g[2, b + i] - g[2, a + i]
        rows[0, i] = e1y * e2z - e1z * e2y
        rows[1, i] = e1z * e2x - e1x * e2z
        rows[2, i] = e1x * e2y - e1y * e2x


@njit(cache=True, error_model="numpy", inline="always")
def _pressure_row(g, a, b, c, ux, uy, uz, k, n, rows, out, at):
    """out[0:3, at + i] = k (r . n) n / |n|, n = rows[0:3, i], r = u - the mean velocity of masses a + i, b + i,
    c + i (planes 3-5 of g, already divided by 3); 0 for a collapsed triangle."""
    for i in range(n):
        rx = ux - (g[3, a + i] + g[3, b + i] + g[3, c + i])
        ry = uy - (g[4, a + i] + g[4, b + i] + g[4, c + i])
        rz = uz - (g[5, a + i] + g[5, b + i] + g[5, c + i])
        nx, ny, nz = rows[0, i], rows[1, i], rows[2, i]
        norm = np.sqrt(nx * nx + ny * ny + nz * nz)
        f = k * (rx * nx + ry * ny + rz * nz) / norm if norm > 0.0 else 0.0
        out[0, at + i] = f * nx
        out[1, at + i] = f * ny
        out[2, at + i] = f * nz


@njit(cache=True, error_model="numpy")
def wind_forces(x, x_last, wind):
    """wind.force = the wind's force on every mass of (x, x_last) at the clock's time. Over the grid's quads
    (a = (i, j), b = (i + 1, j), c = (i, j + 1), d = (i + 1, j + 1)), triangles (a, c, b) and (b, c, d) as
    sim.grid winds them: positions and velocities as planes, then a row of quads at a time each triangle's
    cross and a third of its force (each vertex's share), then each mass gathers the thirds of its up to six
    triangles. Every loop runs along a row over two or three arrays, so each vectorises. One thread."""
    g, force = wind.grid, wind.force
    nh, nw = wind.shape[0], wind.shape[1]
    scale = gust_factor(wind.amplitude, wind.periods, wind.phases, wind.weights, wind.clock[0] * wind.dt)
    ux, uy, uz = wind.velocity[0] * scale, wind.velocity[1] * scale, wind.velocity[2] * scale
    third_v = 1.0 / (3.0 * wind.dt)  # velocities a third each: their sum is the triangle's mean
    for k in range(nh * nw):  # one pass over the masses, each read once
        px, py, pz = x[k, 0], x[k, 1], x[k, 2]
        g[0, k], g[1, k], g[2, k] = px, py, pz
        g[3, k] = (px - x_last[k, 0]) * third_v
        g[4, k] = (py - x_last[k, 1]) * third_v
        g[5, k] = (pz - x_last[k, 2]) * third_v
    m, third_drag, rows = nw - 1, wind.drag / 6.0, wind.rows  # drag (r . c) c / (2 |c|), a third of it
    t1, t2 = wind.quads[0], wind.quads[1]  # (3, (nh + 1) (nw + 1)): quad (i, j) at (j + 1) (nw + 1) + i + 1
    for j in range(nh - 1):
        a, c, at = j * nw, (j + 1) * nw, (j + 1) * (nw + 1) + 1
        _cross_row(g, a, a + 1, c, m, rows)  # (a, c, b)
        _pressure_row(g, a, a + 1, c, ux, uy, uz, third_drag, m, rows, t1, at)
        _cross_row(g, a + 1, c + 1, c, m, rows)  # (b, c, d)
        _pressure_row(g, a + 1, c + 1, c, ux, uy, uz, third_drag, m, rows, t2, at)
    # mass (i, j) is a of quad (i, j) [t1], b of (i - 1, j) [t1, t2], c of (i, j - 1) [t1, t2], d of
    # (i - 1, j - 1) [t2]; the margin of quads holds zeros
    w = nw + 1
    for c in range(3):
        for j in range(nh):
            here, up, out = (j + 1) * w, j * w, j * nw
            for i in range(nw):
                force[c, out + i] = ((t1[c, here + i + 1] + t1[c, here + i] + t2[c, here + i])
                                     + (t1[c, up + i + 1] + t2[c, up + i + 1] + t2[c, up + i]))


@njit(cache=True, error_model="numpy")
def add_wind_step(x_out, pinned, force, scale):
    """x_out += force * scale on every free mass: the wind's part of an explicit step (scale = dt^2 / m)."""
    for i in range(x_out.shape[0]):
        if not pinned[i]:
            for c in range(3):
                x_out[i, c] += force[c, i] * scale
