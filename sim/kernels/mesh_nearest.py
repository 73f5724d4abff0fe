"""The nearest point of a mesh to a point, with the pseudo-normal that tells its inside (Baerentzen and Aanaes
2005): how a mass found inside a closed mesh goes out, and how a ball about a resting mass learns which
triangles lie near it (sim.kernels.mesh_query.gather_near). `g` is sim.kernels.mesh_query.grid_arrays."""
import numpy as np
from numba import njit

from sim.kernels.surface import SURFACE_OFFSET


@njit(cache=True, inline="always")
def closest_point(tri, t, px, py, pz):
    """Closest point of triangle t to p (Ericson, Real-Time Collision Detection 5.1.5), in scalars: (feature,
    qx, qy, qz), the feature 0 face, 1..3 vertex a, b, c, 4..6 edge ab, bc, ca."""
    ax, ay, az = tri[t, 0], tri[t, 1], tri[t, 2]
    bx, by, bz = tri[t, 6], tri[t, 7], tri[t, 8]  # ab
    cx, cy, cz = tri[t, 9], tri[t, 10], tri[t, 11]  # ac
    apx, apy, apz = px - ax, py - ay, pz - az
    d1 = bx * apx + by * apy + bz * apz
    d2 = cx * apx + cy * apy + cz * apz
    if d1 <= 0.0 and d2 <= 0.0:
        return 1, ax, ay, az
    bpx, bpy, bpz = apx - bx, apy - by, apz - bz
    d3 = bx * bpx + by * bpy + bz * bpz
    d4 = cx * bpx + cy * bpy + cz * bpz
    if d3 >= 0.0 and d4 <= d3:
        return 2, ax + bx, ay + by, az + bz
    vc = d1 * d4 - d3 * d2
    if vc <= 0.0 and d1 >= 0.0 and d3 <= 0.0:
        w = d1 / (d1 - d3)
        return 4, ax + w * bx, ay + w * by, az + w * bz
    cpx, cpy, cpz = apx - cx, apy - cy, apz - cz
    d5 = bx * cpx + by * cpy + bz * cpz
    d6 = cx * cpx + cy * cpy + cz * cpz
    if d6 >= 0.0 and d5 <= d6:
        return 3, ax + cx, ay + cy, az + cz
    vb = d5 * d2 - d1 * d6
    if vb <= 0.0 and d2 >= 0.0 and d6 <= 0.0:
        w = d2 / (d2 - d6)
        return 6, ax + w * cx, ay + w * cy, az + w * cz
    va = d3 * d6 - d5 * d4
    if va <= 0.0 and d4 - d3 >= 0.0 and d5 - d6 >= 0.0:
        w = (d4 - d3) / ((d4 - d3) + (d5 - d6))
        return 5, ax + bx + w * (cx - bx), ay + by + w * (cy - by), az + bz + w * (cz - bz)
    den = 1.0 / (va + vb + vc)
    v, w = vb * den, vc * den
    return 0, ax + bx * v + cx * w, ay + by * v + cy * w, az + bz * v + cz * w


@njit(cache=True)
def pseudo_normal(tri, normals, t, feature):
    """The pseudo-normal of a closest point's feature; normals: (vertex_normals, tri_vertices, edge_normals)."""
    vertex_normals, tri_vertices, edge_normals = normals
    if feature == 0:
        return tri[t, 3:6].copy()
    if feature <= 3:
        return vertex_normals[tri_vertices[t, feature - 1]].copy()
    return edge_normals[t, 3 * (feature - 4):3 * (feature - 3)].copy()


@njit(cache=True)
def nearest_surface(g, normals, m, p, point, normal):
    """Nearest point of mesh m to p into `point`, its pseudo-normal into `normal`; the cells are searched in
    growing shells until the best distance is inside the searched block. Returns False for no triangles."""
    tri, _, _, cell_start, cell_tris, lo_all, cell, dims_all, cell_offset, _ = g  # grid_arrays
    lo, h, dims = lo_all[m], cell[m], dims_all[m]
    nx, ny = dims[0], dims[1]
    base = cell_offset[m]
    ci = np.empty(3, dtype=np.int64)
    for c in range(3):
        ci[c] = min(max(int(np.floor((p[c] - lo[c]) / h)), 0), dims[c] - 1)
    outside = 0.0  # distance from p to the grid's box: shells only count beyond it
    for c in range(3):
        outside = max(outside, lo[c] - p[c], p[c] - (lo[c] + dims[c] * h))
    best, best_t, best_f = np.inf, -1, 0
    reach = max(dims[0], dims[1], dims[2])
    for ring in range(reach + 1):
        for k in range(max(ci[2] - ring, 0), min(ci[2] + ring, dims[2] - 1) + 1):
            for j in range(max(ci[1] - ring, 0), min(ci[1] + ring, dims[1] - 1) + 1):
                for i in range(max(ci[0] - ring, 0), min(ci[0] + ring, dims[0] - 1) + 1):
                    if max(abs(i - ci[0]), abs(j - ci[1]), abs(k - ci[2])) != ring:
                        continue
                    c = base + i + nx * (j + ny * k)
                    for e in range(cell_start[c], cell_start[c + 1]):
                        t = cell_tris[e]
                        f, qx, qy, qz = closest_point(tri, t, p[0], p[1], p[2])
                        d = (p[0] - qx) ** 2 + (p[1] - qy) ** 2 + (p[2] - qz) ** 2
                        if d < best:
                            best, best_t, best_f = d, t, f
                            point[0], point[1], point[2] = qx, qy, qz
        if best_t >= 0 and np.sqrt(best) <= ring * h + outside:
            break
    if best_t < 0:
        return False
    normal[:] = pseudo_normal(tri, normals, best_t, best_f)
    return True


@njit(cache=True)
def push_out(g, normals, m, x, i, point, normal):
    """Mass i to the nearest surface point of closed mesh m when it is inside; returns True if it moved."""
    p = x[i].copy()
    if not nearest_surface(g, normals, m, p, point, normal):
        return False
    if (p[0] - point[0]) * normal[0] + (p[1] - point[1]) * normal[1] + (p[2] - point[2]) * normal[2] >= 0.0:
        return False  # outside (or on the surface)
    length = np.sqrt(normal[0] * normal[0] + normal[1] * normal[1] + normal[2] * normal[2])
    for c in range(3):
        x[i, c] = point[c] + SURFACE_OFFSET * normal[c] / length
    return True
