"""Backward Euler with one Newton step (Baraff & Witkin 1998), solved matrix-free by preconditioned CG.

Per substep, with v = (x - x_last)/dt, spring forces f(x), spring Hessian H = -df/dx and damping rate c:
    (M (1 + c dt) + dt^2 H) dv = dt (f + M g - c M v - dt H v),   v' = v + dv,   x' = x + dt v'.
H is a sum of 3x3 blocks, one per spring, k [u u^T + max(0, 1 - rest/l) (I - u u^T)]: the clamp drops the
negative transverse stiffness of a compressed spring so the system stays positive definite (CG needs it).
Pinned masses are held by zeroing their rows of every CG vector (the "filter" of Baraff & Witkin).
"""
import numpy as np
from numba import njit


@njit(cache=True)
def spring_forces_and_blocks(x, springs, rest, ks, force, blocks):
    """force[i] = sum of Hooke forces on mass i; blocks[s] = the 6 entries (xx xy xz yy yz zz) of spring s's
    Hessian block. Serial: the scatter into force would race in parallel."""
    force[:] = 0.0
    for s in range(springs.shape[0]):
        a, b = springs[s, 0], springs[s, 1]
        k = ks[s]
        dx = x[a, 0] - x[b, 0]
        dy = x[a, 1] - x[b, 1]
        dz = x[a, 2] - x[b, 2]
        length = np.sqrt(dx * dx + dy * dy + dz * dz)
        if length == 0.0:
            for e in range(6):
                blocks[s, e] = 0.0
            continue
        ux, uy, uz = dx / length, dy / length, dz / length
        f = k * (length - rest[s])
        force[a, 0] -= f * ux
        force[a, 1] -= f * uy
        force[a, 2] -= f * uz
        force[b, 0] += f * ux
        force[b, 1] += f * uy
        force[b, 2] += f * uz
        t = max(0.0, 1.0 - rest[s] / length)  # transverse stiffness of a stretched spring
        along = k * (1.0 - t)
        across = k * t
        blocks[s, 0] = along * ux * ux + across
        blocks[s, 1] = along * ux * uy
        blocks[s, 2] = along * ux * uz
        blocks[s, 3] = along * uy * uy + across
        blocks[s, 4] = along * uy * uz
        blocks[s, 5] = along * uz * uz + across


@njit(cache=True)
def hessian_product(p, springs, blocks, out):
    """out = H p, H the sum of the spring blocks (each acts on p_a - p_b)."""
    out[:] = 0.0
    for s in range(springs.shape[0]):
        a, b = springs[s, 0], springs[s, 1]
        qx = p[a, 0] - p[b, 0]
        qy = p[a, 1] - p[b, 1]
        qz = p[a, 2] - p[b, 2]
        h = blocks[s]
        hx = h[0] * qx + h[1] * qy + h[2] * qz
        hy = h[1] * qx + h[3] * qy + h[4] * qz
        hz = h[2] * qx + h[4] * qy + h[5] * qz
        out[a, 0] += hx
        out[a, 1] += hy
        out[a, 2] += hz
        out[b, 0] -= hx
        out[b, 1] -= hy
        out[b, 2] -= hz


@njit(cache=True)
def _system_product(p, springs, blocks, diagonal_mass, h2, pinned, out):
    """out = (M (1 + c dt) + dt^2 H) p, with pinned rows zeroed."""
    hessian_product(p, springs, blocks, out)
    for i in range(p.shape[0]):
        for c in range(3):
            out[i, c] = 0.0 if pinned[i] else diagonal_mass * p[i, c] + h2 * out[i, c]


@njit(cache=True)
def _dot(a, b):
    total = 0.0
    for i in range(a.shape[0]):
        for c in range(3):
            total += a[i, c] * b[i, c]
    return total


@njit(cache=True)
def implicit_step(x, x_last, pinned, springs, rest, ks, mass, gravity, damping_rate, dt, tolerance,
                  max_iterations, force, blocks, dv, r, z, p, q, precondition, x_out, x_last_out, extra_on,
                  extra_force):
    """One linearised backward-Euler substep into x_out / x_last_out, with extra_force (the wind) added to the
    springs' where extra_on. Returns the CG iterations used."""
    n = x.shape[0]
    spring_forces_and_blocks(x, springs, rest, ks, force, blocks)
    if extra_on:
        for i in range(n):
            for c in range(3):
                force[i, c] += extra_force[c, i]
    h2 = dt * dt
    diagonal_mass = mass * (1.0 + damping_rate * dt)
    # r = dt (f + M g - c M v) - dt^2 H v, with v = (x - x_last) / dt; q holds v, then H v
    for i in range(n):
        for c in range(3):
            q[i, c] = (x[i, c] - x_last[i, c]) / dt
    hessian_product(q, springs, blocks, z)
    for i in range(n):
        for c in range(3):
            v = q[i, c]
            r[i, c] = 0.0 if pinned[i] else dt * (force[i, c] + mass * gravity[c] - damping_rate * mass * v) \
                - h2 * z[i, c]
    # Jacobi preconditioner: the diagonal of the system
    precondition[:] = diagonal_mass
    for s in range(springs.shape[0]):
        a, b = springs[s, 0], springs[s, 1]
        for c, e in ((0, 0), (1, 3), (2, 5)):
            precondition[a, c] += h2 * blocks[s, e]
            precondition[b, c] += h2 * blocks[s, e]
    dv[:] = 0.0
    for i in range(n):
        for c in range(3):
            z[i, c] = r[i, c] / precondition[i, c]
    p[:] = z
    rz = _dot(r, z)
    target = tolerance * tolerance * _dot(r, r)
    iterations = 0
    while iterations < max_iterations and _dot(r, r) > target and rz > 0.0:
        _system_product(p, springs, blocks, diagonal_mass, h2, pinned, q)
        pq = _dot(p, q)
        if not pq > 0.0:
            break
        alpha = rz / pq
        for i in range(n):
            for c in range(3):
                dv[i, c] += alpha * p[i, c]
                r[i, c] -= alpha * q[i, c]
                z[i, c] = r[i, c] / precondition[i, c]
        rz_next = _dot(r, z)
        beta = rz_next / rz
        rz = rz_next
        for i in range(n):
            for c in range(3):
                p[i, c] = z[i, c] + beta * p[i, c]
        iterations += 1
    for i in range(n):
        for c in range(3):
            xc = x[i, c]
            x_last_out[i, c] = xc
            if pinned[i]:
                x_out[i, c] = xc
            else:
                x_out[i, c] = xc + dt * ((xc - x_last[i, c]) / dt + dv[i, c])
    return iterations
