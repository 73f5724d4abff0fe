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
The grid (sim.mesh_grid) is built once; a cell lists the triangles whose bounding box overlaps it.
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
    cell_state: np.ndarray  # (C,) int8 OUTSIDE / INSIDE / OCCUPIED
    bounds: np.ndarray  # (M, 6) the mesh's box: min xyz, max xyz
    friction: np.ndarray  # (M,)
    closed: np.ndarray  # (M,) bool
    after: np.ndarray  # (N, 3) scratch: where the last pass left each mass
    first: np.ndarray  # (1,) bool: the next pass is the first (after holds nothing yet)


@njit(cache=True, inline="always")
def _span(lo, h, n, a, b):
    """Cells [first, last] of one axis that the interval between a and b touches, clipped to 0..n-1."""
    first = (min(a, b) - lo) / h
    last = (max(a, b) - lo) / h
    i0 = 0 if not first > 0.0 else (n if first >= n else int(first))
    i1 = -1 if not last >= 0.0 else (n - 1 if last >= n else int(last))
    return i0, i1


@njit(cache=True)
def first_crossing(args, m, s, x):
    """The first triangle of mesh m the path s -> x crosses: (triangle, fraction of the path) or (-1, 2)."""
    tri = args.tri
    lo, h = args.lo[m], args.cell[m]
    nx, ny, nz = args.dims[m, 0], args.dims[m, 1], args.dims[m, 2]
    i0, i1 = _span(lo[0], h, nx, s[0], x[0])
    j0, j1 = _span(lo[1], h, ny, s[1], x[1])
    k0, k1 = _span(lo[2], h, nz, s[2], x[2])
    best, best_t = -1, 2.0
    base = args.cell_offset[m]
    for k in range(k0, k1 + 1):
        for j in range(j0, j1 + 1):
            for i in range(i0, i1 + 1):
                c = base + i + nx * (j + ny * k)
                for e in range(args.cell_start[c], args.cell_start[c + 1]):
                    t = args.cell_tris[e]
                    d_now = (x[0] - tri[t, 0]) * tri[t, 3] + (x[1] - tri[t, 1]) * tri[t, 4] + (x[2] - tri[t, 2]) * tri[t, 5]
                    d_last = (s[0] - tri[t, 0]) * tri[t, 3] + (s[1] - tri[t, 1]) * tri[t, 4] + (s[2] - tri[t, 2]) * tri[t, 5]
                    if (d_now >= 0.0) == (d_last >= 0.0):
                        continue
                    f = d_last / (d_last - d_now)
                    if f >= best_t:
                        continue
                    vx = s[0] + f * (x[0] - s[0]) - tri[t, 0]
                    vy = s[1] + f * (x[1] - s[1]) - tri[t, 1]
                    vz = s[2] + f * (x[2] - s[2]) - tri[t, 2]
                    d20 = vx * tri[t, 6] + vy * tri[t, 7] + vz * tri[t, 8]
                    d21 = vx * tri[t, 9] + vy * tri[t, 10] + vz * tri[t, 11]
                    u = (tri[t, D11] * d20 - tri[t, D01] * d21) * tri[t, INV]
                    v = (tri[t, D00] * d21 - tri[t, D01] * d20) * tri[t, INV]
                    if u >= -BARY_EPS and v >= -BARY_EPS and u + v <= 1.0 + BARY_EPS:
                        best, best_t = t, f
    return best, best_t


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


@njit(cache=True)
def _cell_state(args, m, p):
    lo, h = args.lo[m], args.cell[m]
    nx, ny, nz = args.dims[m, 0], args.dims[m, 1], args.dims[m, 2]
    fi, fj, fk = (p[0] - lo[0]) / h, (p[1] - lo[1]) / h, (p[2] - lo[2]) / h
    if not (fi >= 0.0 and fi < nx and fj >= 0.0 and fj < ny and fk >= 0.0 and fk < nz):
        return OUTSIDE
    return args.cell_state[args.cell_offset[m] + int(fi) + nx * (int(fj) + ny * int(fk))]


@njit(cache=True)
def _overlaps(bounds, s, x, pad):
    for c in range(3):
        if max(s[c], x[c]) < bounds[c] - pad or min(s[c], x[c]) > bounds[3 + c] + pad:
            return False
    return True


@njit(cache=True, fastmath=False)
def collide_meshes(x, x_last, pinned, args, contacts):
    """Every mesh on every free mass (see the module's docstring); contacts[i] = 1 where a mesh moved mass i."""
    first = args.first[0]
    after = args.after
    tri = args.tri
    point = np.empty(3)
    normal = np.empty(3)
    s = np.empty(3)
    for i in range(x.shape[0]):
        if pinned[i]:
            continue
        for m in range(args.count):
            pad = args.cell[m]
            near = _overlaps(args.bounds[m], x_last[i], x[i], pad) or (
                not first and _overlaps(args.bounds[m], after[i], x[i], pad))
            if not near:
                continue
            s[:] = x_last[i]
            if not first and (after[i, 0] != s[0] or after[i, 1] != s[1] or after[i, 2] != s[2]):
                t, _ = first_crossing(args, m, after[i], s)
                if t >= 0:  # the stretch limit pulled it through: it came from where the last pass left it
                    s[:] = after[i]
            keep = 1.0 - args.friction[m]
            for _ in range(MAX_CROSSINGS):
                t, _ = first_crossing(args, m, s, x[i])
                if t < 0:
                    break
                d_now = (x[i, 0] - tri[t, 0]) * tri[t, 3] + (x[i, 1] - tri[t, 1]) * tri[t, 4] + (x[i, 2] - tri[t, 2]) * tri[t, 5]
                d_last = (s[0] - tri[t, 0]) * tri[t, 3] + (s[1] - tri[t, 1]) * tri[t, 4] + (s[2] - tri[t, 2]) * tri[t, 5]
                side = 1.0 if d_last >= 0.0 else -1.0
                for c in range(3):
                    nc = tri[t, 3 + c]
                    target = x[i, c] - d_now * nc + side * SURFACE_OFFSET * nc
                    x[i, c] = s[c] + keep * (target - s[c])
                contacts[i] = 1
            else:
                if first_crossing(args, m, s, x[i])[0] >= 0:
                    x[i, :] = s  # a fold it cannot be placed in: it stays on its side
            if args.closed[m]:
                state = _cell_state(args, m, x[i])
                if state == INSIDE or (first and state == OCCUPIED):
                    if push_out(args, m, x, i, point, normal):
                        contacts[i] = 1
    for i in range(x.shape[0]):
        after[i, 0], after[i, 1], after[i, 2] = x[i, 0], x[i, 1], x[i, 2]
    args.first[0] = False
