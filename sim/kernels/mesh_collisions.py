"""Triangle-mesh collisions: the reference's plane rule, extended to the triangles a mass's path crosses.

Per free mass, after the planes and spheres, for each mesh in the scene's order:
- the path from the mass's last position to its new one is tested against the triangles of the grid cells it
  spans; at the first triangle it crosses, the mass goes to that triangle's plane, SURFACE_OFFSET back on the
  side it came from, then friction, in the plane's own arithmetic (a floor of two triangles is the `plane`
  scene). The corrected path is tested again, for the next triangle at a concave fold (MAX_CROSSINGS times,
  then the mass stays where it was): open meshes work from both sides and nothing tunnels at any speed;
- the stretch limit moves masses after this pass, so the path also starts where the last pass left the mass
  (`after`): a mass the limit pulled through a triangle is treated as coming from that side;
- a closed mesh knows its inside by angle-weighted pseudo-normals (Baerentzen and Aanaes 2005): a mass in a
  grid cell that lies wholly inside, or, on the first pass, any mass inside, goes out to the nearest surface
  point.
The grid (sim.mesh_grid) is built once; a cell lists the triangles whose bounding box overlaps it, and a
float32 copy of their planes in cell order rules most of them out before the exact float64 test. A query that
finds nothing leaves, per mass and mesh, a ball (`clear`) about the mass that holds no point of any triangle:
while the paths stay inside it the next passes skip the query (most draped masses between two contacts). Its
radius bounds from below the distance to each triangle of the cells the query read (the larger of the distance
to its plane and to its bounding sphere: a plane alone passes close by wherever the surface curves) and to the
faces of the box those cells fill. The ball is a fact about the mesh in its own frame, valid for every later
pass.
"""
from typing import NamedTuple

import numpy as np
from numba import njit

from sim.kernels.surface import SURFACE_OFFSET

MAX_CROSSINGS = 4  # corrections of one mass's path per mesh per substep before it is left where it was
BARY_EPS = 1e-9  # a path through a shared edge or vertex hits the triangles on either side
OUTSIDE, INSIDE, OCCUPIED = 0, 1, 2  # cell states: empty and outside, empty and inside a closed mesh, has triangles
# columns of MeshArgs.tri: a (first vertex), unit normal, e1 = b - a, e2 = c - a, then barycentric terms
A, N, E1, E2, D00, D01, D11, INV = 0, 3, 6, 9, 12, 13, 14, 15
TRI_COLUMNS = 16


class MeshArgs(NamedTuple):
    """Every mesh of the scene, concatenated; built once by sim.mesh_grid.mesh_args."""
    count: int  # meshes; 0: the pass is skipped
    tri: np.ndarray  # (T, TRI_COLUMNS) float64
    tri_vertices: np.ndarray  # (T, 3) int64, into vertex_normals
    vertex_normals: np.ndarray  # (V, 3) angle-weighted pseudo-normals (closed meshes; zeros otherwise)
    edge_normals: np.ndarray  # (T, 9) pseudo-normals of edges ab, bc, ca
    lo: np.ndarray  # (M, 3) grid corner
    cell: np.ndarray  # (M,) cell size
    dims: np.ndarray  # (M, 3) int64 cells per axis
    cell_offset: np.ndarray  # (M,) int64 first cell of the mesh in cell_start / cell_state
    cell_start: np.ndarray  # (C + 1,) int64 into cell_tris
    cell_tris: np.ndarray  # (E,) int64 global triangle indices
    cell_planes: np.ndarray  # (E, 4) float32 the entries' planes (unit normal, offset n . a), in cell order
    cell_spheres: np.ndarray  # (E, 4) float32 the entries' bounding spheres (centre, radius rounded up)
    margin: np.ndarray  # (M,) how far a float32 plane distance can be from the exact one, and more
    cell_state: np.ndarray  # (C,) int8 OUTSIDE / INSIDE / OCCUPIED
    bounds: np.ndarray  # (M, 6) the mesh's box: min xyz, max xyz
    friction: np.ndarray  # (M,)
    closed: np.ndarray  # (M,) bool
    after: np.ndarray  # (N, 3) scratch: where the last pass left each mass
    clear: np.ndarray  # (M, N, 4) scratch: a point and a radius about it within which the mass crosses nothing
    first: np.ndarray  # (1,) bool: the next pass is the first (after holds nothing yet)


@njit(cache=True, inline="always")
def _span(lo, inv_h, n, a, b):
    """Cells [first, last] of one axis that the interval between a and b touches, clipped to 0..n-1 (a point
    within rounding of a cell's face may fall either side: the triangles are binned with a margin)."""
    first = (min(a, b) - lo) * inv_h
    last = (max(a, b) - lo) * inv_h
    i0 = 0 if not first > 0.0 else (n if first >= n else int(first))
    i1 = -1 if not last >= 0.0 else (n - 1 if last >= n else int(last))
    return i0, i1


@njit(cache=True, inline="always")
def first_crossing(g, m, sx, sy, sz, xx, xy, xz):
    """The first triangle of mesh m the path s -> x crosses: (triangle, fraction of the path, clearance) with
    triangle -1 and fraction 2 for none. Clearance: how far from x no point of the mesh lies (a lower bound; see
    the module's doc). Coordinates come as scalars:
    array views made per mass cost more than the test itself, and so does reading a field of MeshArgs (a
    reference count taken and dropped): `g` is grid_arrays(args), read once a pass."""
    tri, planes, spheres, cell_start, cell_tris, lo, cell, dims, cell_offset, margins = g
    margin = margins[m]
    inv_h = 1.0 / cell[m]
    nx, ny, nz = dims[m, 0], dims[m, 1], dims[m, 2]
    i0, i1 = _span(lo[m, 0], inv_h, nx, sx, xx)
    j0, j1 = _span(lo[m, 1], inv_h, ny, sy, xy)
    k0, k1 = _span(lo[m, 2], inv_h, nz, sz, xz)
    best, best_t = -1, 2.0
    base = cell_offset[m]
    # the faces of the box of cells read (x is inside it, or off the grid, where nothing lies)
    fx = (xx - lo[m, 0]) * inv_h
    fy = (xy - lo[m, 1]) * inv_h
    fz = (xz - lo[m, 2]) * inv_h
    clearance = min(fx - i0, i1 + 1 - fx, fy - j0, j1 + 1 - fy, fz - k0, k1 + 1 - fz) * cell[m] - margin
    for k in range(k0, k1 + 1):
        for j in range(j0, j1 + 1):
            for i in range(i0, i1 + 1):
                c = base + i + nx * (j + ny * k)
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
                    ax, ay, az, nnx, nny, nnz = tri[t, 0], tri[t, 1], tri[t, 2], tri[t, 3], tri[t, 4], tri[t, 5]
                    d_now = (xx - ax) * nnx + (xy - ay) * nny + (xz - az) * nnz
                    d_last = (sx - ax) * nnx + (sy - ay) * nny + (sz - az) * nnz
                    if (d_now >= 0.0) == (d_last >= 0.0):
                        continue
                    f = d_last / (d_last - d_now)
                    if f >= best_t:
                        continue
                    vx = sx + f * (xx - sx) - ax
                    vy = sy + f * (xy - sy) - ay
                    vz = sz + f * (xz - sz) - az
                    d20 = vx * tri[t, 6] + vy * tri[t, 7] + vz * tri[t, 8]
                    d21 = vx * tri[t, 9] + vy * tri[t, 10] + vz * tri[t, 11]
                    u = (tri[t, D11] * d20 - tri[t, D01] * d21) * tri[t, INV]
                    v = (tri[t, D00] * d21 - tri[t, D01] * d20) * tri[t, INV]
                    if u >= -BARY_EPS and v >= -BARY_EPS and u + v <= 1.0 + BARY_EPS:
                        best, best_t = t, f
    return best, best_t, clearance


@njit(cache=True, inline="always")
def _dot(u, v):
    return u[0] * v[0] + u[1] * v[1] + u[2] * v[2]


@njit(cache=True)
def closest_on_triangle(args, t, p, out):
    """Closest point of triangle t to p into out (Ericson, Real-Time Collision Detection 5.1.5); returns the
    feature: 0 face, 1..3 vertex a, b, c, 4..6 edge ab, bc, ca."""
    tri = args.tri
    a = tri[t, 0:3]
    ab = tri[t, 6:9]
    ac = tri[t, 9:12]
    ap = p - a
    d1, d2 = _dot(ab, ap), _dot(ac, ap)
    if d1 <= 0.0 and d2 <= 0.0:
        out[:] = a
        return 1
    bp = ap - ab
    d3, d4 = _dot(ab, bp), _dot(ac, bp)
    if d3 >= 0.0 and d4 <= d3:
        out[:] = a + ab
        return 2
    vc = d1 * d4 - d3 * d2
    if vc <= 0.0 and d1 >= 0.0 and d3 <= 0.0:
        out[:] = a + d1 / (d1 - d3) * ab
        return 4
    cp = ap - ac
    d5, d6 = _dot(ab, cp), _dot(ac, cp)
    if d6 >= 0.0 and d5 <= d6:
        out[:] = a + ac
        return 3
    vb = d5 * d2 - d1 * d6
    if vb <= 0.0 and d2 >= 0.0 and d6 <= 0.0:
        out[:] = a + d2 / (d2 - d6) * ac
        return 6
    va = d3 * d6 - d5 * d4
    if va <= 0.0 and d4 - d3 >= 0.0 and d5 - d6 >= 0.0:
        w = (d4 - d3) / ((d4 - d3) + (d5 - d6))
        out[:] = a + ab + w * (ac - ab)
        return 5
    den = 1.0 / (va + vb + vc)
    out[:] = a + ab * (vb * den) + ac * (vc * den)
    return 0


@njit(cache=True)
def pseudo_normal(args, t, feature):
    if feature == 0:
        return args.tri[t, 3:6].copy()
    if feature <= 3:
        return args.vertex_normals[args.tri_vertices[t, feature - 1]].copy()
    return args.edge_normals[t, 3 * (feature - 4):3 * (feature - 3)].copy()


@njit(cache=True)
def nearest_surface(args, m, p, point, normal):
    """Nearest point of mesh m to p into `point`, its pseudo-normal into `normal`; the cells are searched in
    growing shells until the best distance is inside the searched block. Returns False for no triangles."""
    lo, h, dims = args.lo[m], args.cell[m], args.dims[m]
    nx, ny = dims[0], dims[1]
    base = args.cell_offset[m]
    ci = np.empty(3, dtype=np.int64)
    for c in range(3):
        ci[c] = min(max(int(np.floor((p[c] - lo[c]) / h)), 0), dims[c] - 1)
    outside = 0.0  # distance from p to the grid's box: shells only count beyond it
    for c in range(3):
        outside = max(outside, lo[c] - p[c], p[c] - (lo[c] + dims[c] * h))
    best, best_t, best_f = np.inf, -1, 0
    q = np.empty(3)
    reach = max(dims[0], dims[1], dims[2])
    for ring in range(reach + 1):
        for k in range(max(ci[2] - ring, 0), min(ci[2] + ring, dims[2] - 1) + 1):
            for j in range(max(ci[1] - ring, 0), min(ci[1] + ring, dims[1] - 1) + 1):
                for i in range(max(ci[0] - ring, 0), min(ci[0] + ring, dims[0] - 1) + 1):
                    if max(abs(i - ci[0]), abs(j - ci[1]), abs(k - ci[2])) != ring:
                        continue
                    c = base + i + nx * (j + ny * k)
                    for e in range(args.cell_start[c], args.cell_start[c + 1]):
                        t = args.cell_tris[e]
                        f = closest_on_triangle(args, t, p, q)
                        d = (p[0] - q[0]) ** 2 + (p[1] - q[1]) ** 2 + (p[2] - q[2]) ** 2
                        if d < best:
                            best, best_t, best_f = d, t, f
                            point[:] = q
        if best_t >= 0 and np.sqrt(best) <= ring * h + outside:
            break
    if best_t < 0:
        return False
    normal[:] = pseudo_normal(args, best_t, best_f)
    return True


@njit(cache=True)
def push_out(args, m, x, i, point, normal):
    """Mass i to the nearest surface point of closed mesh m when it is inside; returns True if it moved."""
    p = x[i].copy()
    if not nearest_surface(args, m, p, point, normal):
        return False
    if (p[0] - point[0]) * normal[0] + (p[1] - point[1]) * normal[1] + (p[2] - point[2]) * normal[2] >= 0.0:
        return False  # outside (or on the surface)
    length = np.sqrt(_dot(normal, normal))
    for c in range(3):
        x[i, c] = point[c] + SURFACE_OFFSET * normal[c] / length
    return True


@njit(cache=True, inline="always")
def grid_arrays(args):
    return (args.tri, args.cell_planes, args.cell_spheres, args.cell_start, args.cell_tris, args.lo, args.cell,
            args.dims, args.cell_offset, args.margin)


@njit(cache=True, inline="always")
def _cell_state(cell_state, g, m, px, py, pz):
    _, _, _, _, _, lo, cell, dims, cell_offset, _ = g
    h = cell[m]
    nx, ny, nz = dims[m, 0], dims[m, 1], dims[m, 2]
    fi, fj, fk = (px - lo[m, 0]) / h, (py - lo[m, 1]) / h, (pz - lo[m, 2]) / h
    if not (fi >= 0.0 and fi < nx and fj >= 0.0 and fj < ny and fk >= 0.0 and fk < nz):
        return OUTSIDE
    return cell_state[cell_offset[m] + int(fi) + nx * (int(fj) + ny * int(fk))]


@njit(cache=True, inline="always")
def _overlaps(b, m, sx, sy, sz, xx, xy, xz, pad):
    """Whether the box of s and x comes within pad of mesh m's box b[m]."""
    return not (max(sx, xx) < b[m, 0] - pad or min(sx, xx) > b[m, 3] + pad or
                max(sy, xy) < b[m, 1] - pad or min(sy, xy) > b[m, 4] + pad or
                max(sz, xz) < b[m, 2] - pad or min(sz, xz) > b[m, 5] + pad)


@njit(cache=True, fastmath=False)
def collide_meshes(x, x_last, pinned, args, contacts):
    """Every mesh on every free mass (see the module's docstring); contacts[i] = 1 where a mesh moved mass i."""
    first = args.first[0]
    after, clear, bounds, closed, friction, cell_state = (args.after, args.clear, args.bounds, args.closed,
                                                          args.friction, args.cell_state)
    g = grid_arrays(args)
    tri, cell = args.tri, args.cell
    count = args.count
    point = np.empty(3)
    normal = np.empty(3)
    for i in range(x.shape[0]):
        if pinned[i]:
            continue
        for m in range(count):
            pad = cell[m]
            xx, xy, xz = x[i, 0], x[i, 1], x[i, 2]
            sx, sy, sz = x_last[i, 0], x_last[i, 1], x_last[i, 2]
            ax, ay, az = after[i, 0], after[i, 1], after[i, 2]
            moved = not first and (ax != sx or ay != sy or az != sz)
            if not (_overlaps(bounds, m, sx, sy, sz, xx, xy, xz, pad) or
                    (moved and _overlaps(bounds, m, ax, ay, az, xx, xy, xz, pad))):
                continue
            cx, cy, cz, radius = clear[m, i, 0], clear[m, i, 1], clear[m, i, 2], clear[m, i, 3]
            if not first and radius > 0.0:
                # every point of the paths within `radius` of where a query found nothing near: no crossing
                r2 = max((xx - cx) ** 2 + (xy - cy) ** 2 + (xz - cz) ** 2, (sx - cx) ** 2 + (sy - cy) ** 2 + (sz - cz) ** 2,
                         (ax - cx) ** 2 + (ay - cy) ** 2 + (az - cz) ** 2)
                if r2 < radius * radius:
                    if closed[m] and _cell_state(cell_state, g, m, xx, xy, xz) == INSIDE:
                        if push_out(args, m, x, i, point, normal):
                            contacts[i] = 1
                    continue
            clear[m, i, 3] = -1.0
            if moved and first_crossing(g, m, ax, ay, az, sx, sy, sz)[0] >= 0:
                sx, sy, sz = ax, ay, az  # the stretch limit pulled it through: it came from where the pass left it
            keep = 1.0 - friction[m]
            for crossing in range(MAX_CROSSINGS):
                t, _, room = first_crossing(g, m, sx, sy, sz, xx, xy, xz)
                if t < 0:
                    if crossing == 0 and room > 0.0:
                        clear[m, i, 0], clear[m, i, 1], clear[m, i, 2], clear[m, i, 3] = xx, xy, xz, room
                    break
                px, py, pz, nx, ny, nz = tri[t, 0], tri[t, 1], tri[t, 2], tri[t, 3], tri[t, 4], tri[t, 5]
                d_now = (xx - px) * nx + (xy - py) * ny + (xz - pz) * nz
                d_last = (sx - px) * nx + (sy - py) * ny + (sz - pz) * nz
                side = 1.0 if d_last >= 0.0 else -1.0
                xx = sx + keep * (xx - d_now * nx + side * SURFACE_OFFSET * nx - sx)
                xy = sy + keep * (xy - d_now * ny + side * SURFACE_OFFSET * ny - sy)
                xz = sz + keep * (xz - d_now * nz + side * SURFACE_OFFSET * nz - sz)
                contacts[i] = 1
            else:
                if first_crossing(g, m, sx, sy, sz, xx, xy, xz)[0] >= 0:
                    xx, xy, xz = sx, sy, sz  # a fold it cannot be placed in: it stays on its side
            x[i, 0], x[i, 1], x[i, 2] = xx, xy, xz
            if closed[m]:
                state = _cell_state(cell_state, g, m, xx, xy, xz)
                if state == INSIDE or (first and state == OCCUPIED):
                    if push_out(args, m, x, i, point, normal):
                        contacts[i] = 1
    for i in range(x.shape[0]):
        after[i, 0], after[i, 1], after[i, 2] = x[i, 0], x[i, 1], x[i, 2]
    args.first[0] = False
