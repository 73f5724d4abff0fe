"""Which triangle of a mesh a mass's path crosses first: through the mesh's grid (first_crossing), or through
the short list of a ball about a resting mass (listed_crossing), with the same answer.

A draped mass crosses the surface, or comes within reach of it, every substep, so the clearance ball of
sim.kernels.mesh_collisions stays empty and the grid is queried again and again, at a few hundred
nanoseconds a query. Instead, where a mass crossed the mesh and moves slowly, gather_near lists the NEAR
triangles nearest it and a radius within which no other triangle has a point. While a path lies in that ball
the crossed triangles are among the listed ones, so the first of them is the first of the grid's: the
crossing with the smallest fraction of the path. Only where two listed triangles cross at the very same
fraction would the grid's order decide; that case goes to the grid.
"""
import numpy as np
from numba import njit

from sim.kernels.mesh_nearest import closest_point

BARY_EPS = 1e-9  # a path through a shared edge or vertex hits the triangles on either side
# columns of MeshArgs.tri: a (first vertex), unit normal, e1 = b - a, e2 = c - a, then barycentric terms
A, N, E1, E2, D00, D01, D11, INV = 0, 3, 6, 9, 12, 13, 14, 15
TRI_COLUMNS = 16
NEAR = 4  # triangles a ball may list: a mass on a face, by an edge, or by most vertices
NEAR_REACH = 0.5  # the half side, in cells, of the cube gather_near reads: a ball's radius at most
TIE = -2  # listed_crossing: two listed triangles cross at one fraction
EMPTY_MAX = 127  # MeshArgs.cell_empty's cap (int8)


@njit(cache=True, inline="always")
def grid_arrays(args):
    """The grid's arrays out of MeshArgs, read once a pass (a field read per mass takes a reference count)."""
    return (args.tri, args.cell_planes, args.cell_spheres, args.cell_start, args.cell_tris, args.lo, args.cell,
            args.dims, args.cell_offset, args.margin, args.cell_empty, args.corner_dist, args.corner_offset)


@njit(cache=True, inline="always")
def cell_span(lo, inv_h, n, a, b):
    """Cells [first, last] of one axis that the interval between a and b touches, clipped to 0..n-1 (a point
    within rounding of a cell's face may fall either side: the triangles are binned with a margin)."""
    first = (min(a, b) - lo) * inv_h
    last = (max(a, b) - lo) * inv_h
    i0 = 0 if not first > 0.0 else (n if first >= n else int(first))
    i1 = -1 if not last >= 0.0 else (n - 1 if last >= n else int(last))
    return i0, i1


@njit(cache=True, inline="always")
def cells_about(lo, cell, dims, m, px, py, pz, r):
    """(i0, i1, j0, j1, k0, k1): the cells of mesh m's grid that the cube of half side r about p touches."""
    inv_h = 1.0 / cell[m]
    i0, i1 = cell_span(lo[m, 0], inv_h, dims[m, 0], px - r, px + r)
    j0, j1 = cell_span(lo[m, 1], inv_h, dims[m, 1], py - r, py + r)
    k0, k1 = cell_span(lo[m, 2], inv_h, dims[m, 2], pz - r, pz + r)
    return i0, i1, j0, j1, k0, k1


@njit(cache=True, inline="always")
def plane_distances(tri, t, sx, sy, sz, xx, xy, xz):
    """The signed distances of x and of s from triangle t's plane."""
    ax, ay, az, nnx, nny, nnz = tri[t, 0], tri[t, 1], tri[t, 2], tri[t, 3], tri[t, 4], tri[t, 5]
    d_now = (xx - ax) * nnx + (xy - ay) * nny + (xz - az) * nnz
    d_last = (sx - ax) * nnx + (sy - ay) * nny + (sz - az) * nnz
    return d_now, d_last


@njit(cache=True, inline="always")
def fraction_from(tri, t, d_now, d_last, sx, sy, sz, xx, xy, xz, below):
    """crossing_fraction from the path's plane_distances."""
    if (d_now >= 0.0) == (d_last >= 0.0):
        return 2.0
    f = d_last / (d_last - d_now)
    if f >= below:
        return 2.0
    vx = sx + f * (xx - sx) - tri[t, 0]
    vy = sy + f * (xy - sy) - tri[t, 1]
    vz = sz + f * (xz - sz) - tri[t, 2]
    d20 = vx * tri[t, 6] + vy * tri[t, 7] + vz * tri[t, 8]
    d21 = vx * tri[t, 9] + vy * tri[t, 10] + vz * tri[t, 11]
    u = (tri[t, D11] * d20 - tri[t, D01] * d21) * tri[t, INV]
    v = (tri[t, D00] * d21 - tri[t, D01] * d20) * tri[t, INV]
    if u >= -BARY_EPS and v >= -BARY_EPS and u + v <= 1.0 + BARY_EPS:
        return f
    return 2.0


@njit(cache=True, inline="always")
def crossing_fraction(tri, t, sx, sy, sz, xx, xy, xz, below):
    """The exact test: the fraction (0..1) of the path s -> x at which it crosses triangle t, or 2.0 where it
    does not, or not before `below`."""
    d_now, d_last = plane_distances(tri, t, sx, sy, sz, xx, xy, xz)
    return fraction_from(tri, t, d_now, d_last, sx, sy, sz, xx, xy, xz, below)


@njit(cache=True, inline="always")
def first_crossing(g, m, sx, sy, sz, xx, xy, xz):
    """The first triangle of mesh m the path s -> x crosses: (triangle, fraction of the path, clearance) with
    triangle -1 and fraction 2 for none. Clearance: how far from x no point of the mesh lies (a lower bound; see
    sim.kernels.mesh_collisions). Coordinates come as scalars: array views made per mass cost more than the
    test itself; `g` is grid_arrays(args). Where every cell read is empty, the clearance reaches as far as the
    empty cells about them (MeshArgs.cell_empty): far from the surface a mass's ball is not held to its cell."""
    tri, planes, spheres, cell_start, cell_tris, lo, cell, dims, cell_offset, margins, cell_empty, _, _ = g
    margin = margins[m]
    inv_h = 1.0 / cell[m]
    nx, ny, nz = dims[m, 0], dims[m, 1], dims[m, 2]
    i0, i1 = cell_span(lo[m, 0], inv_h, nx, sx, xx)
    j0, j1 = cell_span(lo[m, 1], inv_h, ny, sy, xy)
    k0, k1 = cell_span(lo[m, 2], inv_h, nz, sz, xz)
    best, best_t = -1, 2.0
    base = cell_offset[m]
    # the faces of the box of cells read (x is inside it, or off the grid, where nothing lies)
    fx = (xx - lo[m, 0]) * inv_h
    fy = (xy - lo[m, 1]) * inv_h
    fz = (xz - lo[m, 2]) * inv_h
    clearance = min(fx - i0, i1 + 1 - fx, fy - j0, j1 + 1 - fy, fz - k0, k1 + 1 - fz) * cell[m] - margin
    empty = EMPTY_MAX  # the fewest empty rings about a cell read
    for k in range(k0, k1 + 1):
        for j in range(j0, j1 + 1):
            for i in range(i0, i1 + 1):
                c = base + i + nx * (j + ny * k)
                empty = min(empty, cell_empty[c])
                for e in range(cell_start[c], cell_start[c + 1]):
                    # a float32 copy of the planes, in cell order, rules out most triangles reading memory in a
                    # row; only one the path may cross (by more than its rounding) takes the exact test
                    pn0, pn1, pn2, po = planes[e, 0], planes[e, 1], planes[e, 2], planes[e, 3]
                    f_now = xx * pn0 + xy * pn1 + xz * pn2 - po
                    f_last = sx * pn0 + sy * pn1 + sz * pn2 - po
                    plane = abs(f_now) - 2.0 * margin
                    if plane < clearance:  # is the triangle, not only its plane, this near? (its sphere tells)
                        sr = spheres[e, 3] + margin
                        reach = clearance + sr
                        dx, dy, dz = xx - spheres[e, 0], xy - spheres[e, 1], xz - spheres[e, 2]
                        d2 = dx * dx + dy * dy + dz * dz
                        if d2 < reach * reach:
                            clearance = max(plane, np.sqrt(d2) - sr)
                    if (f_now > margin and f_last > margin) or (f_now < -margin and f_last < -margin):
                        continue
                    t = cell_tris[e]
                    f = crossing_fraction(tri, t, sx, sy, sz, xx, xy, xz, best_t)
                    if f < best_t:
                        best, best_t = t, f
    if empty > 1 and i0 <= i1 and j0 <= j1 and k0 <= k1:  # no triangle within empty - 1 cells of those read
        grow = empty - 1
        clearance = min(fx - (i0 - grow), i1 + 1 + grow - fx, fy - (j0 - grow), j1 + 1 + grow - fy,
                        fz - (k0 - grow), k1 + 1 + grow - fz) * cell[m] - margin
    return best, best_t, clearance


@njit(cache=True, inline="always")
def distance_bound(g, m, px, py, pz):
    """A lower bound on the distance from p to mesh m, less the margin (negative near the surface or off the
    grid): the better of the corners of p's cell (a corner's distance less p's distance to it: the triangle
    inequality) and of its empty rings (no triangle in the cube of cells about p's that they leave empty).
    It holds for any point, so a path that stays within it of p crosses nothing."""
    lo, cell, dims, cell_offset, margins, cell_empty, corner_dist, corner_offset = (g[5], g[6], g[7], g[8], g[9],
                                                                                   g[10], g[11], g[12])
    h = cell[m]
    nx, ny, nz = dims[m, 0], dims[m, 1], dims[m, 2]
    fx, fy, fz = (px - lo[m, 0]) / h, (py - lo[m, 1]) / h, (pz - lo[m, 2]) / h
    if not (fx >= 0.0 and fx < nx and fy >= 0.0 and fy < ny and fz >= 0.0 and fz < nz):
        return -1.0
    i, j, k = int(fx), int(fy), int(fz)
    rings = cell_empty[cell_offset[m] + i + nx * (j + ny * k)]
    best = (rings - 1 + min(fx - i, i + 1 - fx, fy - j, j + 1 - fy, fz - k, k + 1 - fz)) * h if rings > 0 else -h
    base = corner_offset[m]
    for dk in range(2):
        for dj in range(2):
            for di in range(2):  # each corner where sim.kernels.mesh_nearest.corner_distances put it
                vx, vy, vz = lo[m, 0] + (i + di) * h, lo[m, 1] + (j + dj) * h, lo[m, 2] + (k + dk) * h
                d = corner_dist[base + (i + di) + (nx + 1) * ((j + dj) + (ny + 1) * (k + dk))]
                best = max(best, d - np.sqrt((px - vx) ** 2 + (py - vy) ** 2 + (pz - vz) ** 2))
    return best - margins[m]


@njit(cache=True, inline="always")
def listed_crossing(tri, near, count, m, i, sx, sy, sz, xx, xy, xz):
    """first_crossing's (triangle, fraction) for a path inside mass i's ball, from its `count` listed
    triangles near[m, i]: the crossing with the smallest fraction, or TIE where two share it; then the least
    distance from x to a listed triangle's plane (no listed triangle comes nearer)."""
    best, best_t, room = -1, 2.0, np.inf
    for k in range(count):
        t = near[m, i, k]
        d_now, d_last = plane_distances(tri, t, sx, sy, sz, xx, xy, xz)
        room = min(room, abs(d_now))
        f = fraction_from(tri, t, d_now, d_last, sx, sy, sz, xx, xy, xz, 2.0)
        if f < best_t:
            best, best_t = t, f
        elif f == best_t and f < 2.0:
            best = TIE
    return best, best_t, room


@njit(cache=True)
def gather_near(g, m, px, py, pz, near_row, dist):
    """The NEAR triangles of mesh m nearest the point p into near_row, and a radius within which no other
    triangle has a point: returns (count, radius), radius <= 0 for no ball. Reads the cells of the cube of half
    side NEAR_REACH cells about p; a triangle's float32 bounding sphere rules it out before the exact distance.
    `cut` only shrinks and every triangle left out is at least `cut` away; the rounding of the distances is far
    below the float32 margin taken off the radius."""
    tri, planes, spheres, cell_start, cell_tris, lo, cell, dims, cell_offset, margins, _, _, _ = g
    margin = margins[m]
    h = cell[m]
    reach = NEAR_REACH * h
    nx, ny = dims[m, 0], dims[m, 1]
    i0, i1, j0, j1, k0, k1 = cells_about(lo, cell, dims, m, px, py, pz, reach)
    base = cell_offset[m]
    cut = reach  # beyond the cube's faces (or off the grid, where nothing lies)
    count = 0
    for k in range(k0, k1 + 1):
        for j in range(j0, j1 + 1):
            for i in range(i0, i1 + 1):
                c = base + i + nx * (j + ny * k)
                for e in range(cell_start[c], cell_start[c + 1]):
                    dx, dy, dz = px - spheres[e, 0], py - spheres[e, 1], pz - spheres[e, 2]
                    if np.sqrt(dx * dx + dy * dy + dz * dz) - spheres[e, 3] - margin >= cut:
                        continue
                    t = cell_tris[e]
                    listed = False
                    for n in range(count):
                        listed = listed or near_row[n] == t
                    if listed:
                        continue
                    _, qx, qy, qz = closest_point(tri, t, px, py, pz)
                    d = np.sqrt((px - qx) ** 2 + (py - qy) ** 2 + (pz - qz) ** 2)
                    if not d >= 0.0:  # a degenerate triangle's NaN: listed, as if it touched p
                        d = 0.0
                    if d >= cut:
                        continue
                    if count < NEAR:
                        near_row[count], dist[count] = t, d
                        count += 1
                        continue
                    far = 0
                    for n in range(1, NEAR):
                        if dist[n] > dist[far]:
                            far = n
                    if dist[far] > d:  # t displaces the farthest listed one, which bounds the ball now
                        cut = dist[far]
                        near_row[far], dist[far] = t, d
                    else:
                        cut = d
    return count, cut - margin
