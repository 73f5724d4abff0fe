"""The nearest point of a mesh to a point, with the pseudo-normal that tells its inside (Baerentzen and Aanaes
2005): how a mass found inside a closed mesh goes out, and how a ball about a resting mass learns which
triangles lie near it (sim.kernels.mesh_query.gather_near); and, once per mesh, how far each corner of its grid
lies from it (corner_distances, for sim.kernels.mesh_query.distance_bound). `g` is
sim.kernels.mesh_query.grid_arrays."""
import numpy as np
from numba import njit, prange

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
def pseudo_normal(tri, normals, t, feature, normal):
    """The pseudo-normal of a closest point's feature into `normal`; normals: (vertex_normals, tri_vertices,
    edge_normals)."""
    vertex_normals, tri_vertices, edge_normals = normals
    if feature == 0:
        source, first = tri[t], 3
    elif feature <= 3:
        source, first = vertex_normals[tri_vertices[t, feature - 1]], 0
    else:
        source, first = edge_normals[t], 3 * (feature - 4)
    for c in range(3):
        normal[c] = source[first + c]


# These allocate nothing (scalars, and the caller's point and normal): sim.kernels.mesh_collisions.mesh_range,
# which calls push_out, is compiled without reference counts, and so is everything it calls.
@njit(cache=True)
def nearest_surface(g, normals, m, px, py, pz, point, normal):
    """Nearest point of mesh m to p into `point`, its pseudo-normal into `normal`; the cells are searched in
    growing shells until the best distance is inside the searched block. Returns False for no triangles."""
    tri, _, _, cell_start, cell_tris, lo_all, cell, dims_all, cell_offset, _, _, _, _ = g  # grid_arrays
    h = cell[m]
    nx, ny, nz = dims_all[m, 0], dims_all[m, 1], dims_all[m, 2]
    lx, ly, lz = lo_all[m, 0], lo_all[m, 1], lo_all[m, 2]
    base = cell_offset[m]
    ci = min(max(int(np.floor((px - lx) / h)), 0), nx - 1)
    cj = min(max(int(np.floor((py - ly) / h)), 0), ny - 1)
    ck = min(max(int(np.floor((pz - lz) / h)), 0), nz - 1)
    outside = 0.0  # distance from p to the grid's box: shells only count beyond it
    outside = max(outside, lx - px, px - (lx + nx * h))
    outside = max(outside, ly - py, py - (ly + ny * h))
    outside = max(outside, lz - pz, pz - (lz + nz * h))
    best, best_t, best_f = np.inf, -1, 0
    reach = max(nx, ny, nz)
    for ring in range(reach + 1):
        for k in range(max(ck - ring, 0), min(ck + ring, nz - 1) + 1):
            for j in range(max(cj - ring, 0), min(cj + ring, ny - 1) + 1):
                for i in range(max(ci - ring, 0), min(ci + ring, nx - 1) + 1):
                    if max(abs(i - ci), abs(j - cj), abs(k - ck)) != ring:
                        continue
                    c = base + i + nx * (j + ny * k)
                    for e in range(cell_start[c], cell_start[c + 1]):
                        t = cell_tris[e]
                        f, qx, qy, qz = closest_point(tri, t, px, py, pz)
                        d = (px - qx) ** 2 + (py - qy) ** 2 + (pz - qz) ** 2
                        if d < best:
                            best, best_t, best_f = d, t, f
                            point[0], point[1], point[2] = qx, qy, qz
        if best_t >= 0 and np.sqrt(best) <= ring * h + outside:
            break
    if best_t < 0:
        return False
    pseudo_normal(tri, normals, best_t, best_f, normal)
    return True


@njit(cache=True)
def push_out(g, normals, m, x, i, point, normal):
    """Mass i to the nearest surface point of closed mesh m when it is inside; returns True if it moved."""
    px, py, pz = x[i, 0], x[i, 1], x[i, 2]
    if not nearest_surface(g, normals, m, px, py, pz, point, normal):
        return False
    if (px - point[0]) * normal[0] + (py - point[1]) * normal[1] + (pz - point[2]) * normal[2] >= 0.0:
        return False  # outside (or on the surface)
    length = np.sqrt(normal[0] * normal[0] + normal[1] * normal[1] + normal[2] * normal[2])
    for c in range(3):
        x[i, c] = point[c] + SURFACE_OFFSET * normal[c] / length
    return True


@njit(cache=True, parallel=True)
def corner_distances(tri, cell_start, cell_tris, cell_spheres, cell_empty, lo, h, dims, margin):
    """The distance from each corner of a mesh's grid to its nearest triangle, capped at one cell: (nx + 1) *
    (ny + 1) * (nz + 1) float32 values, x fastest, each rounded down (a lower bound still). A triangle with a
    point within a cell's side of a corner (on every axis) is listed by one of the corner's eight cells, so
    those alone decide; none there: at least a cell away. The eight cells lie about the one at the corner's
    own index (clipped to the grid), so where that cell has two empty rings (cell_empty) none of them holds a
    triangle: most corners are answered so. A triangle whose bounding sphere (MeshArgs.cell_spheres, with the
    float32 margin) puts it no nearer than the best so far is passed over; a degenerate one (its barycentric
    inverse 0) never is, since its closest point may be NaN, which counts as touching the corner."""
    nx, ny, nz = dims[0], dims[1], dims[2]
    out = np.empty((nx + 1) * (ny + 1) * (nz + 1), dtype=np.float32)
    for k in prange(nz + 1):
        for j in range(ny + 1):
            for i in range(nx + 1):
                best = h
                own = int(min(i, nx - 1) + nx * (min(j, ny - 1) + ny * min(k, nz - 1)))
                if cell_empty[own] < 2:
                    vx, vy, vz = lo[0] + i * h, lo[1] + j * h, lo[2] + k * h
                    for ck in range(max(k - 1, 0), min(k, nz - 1) + 1):
                        for cj in range(max(j - 1, 0), min(j, ny - 1) + 1):
                            for ci in range(max(i - 1, 0), min(i, nx - 1) + 1):
                                c = ci + nx * (cj + ny * ck)
                                for e in range(cell_start[c], cell_start[c + 1]):
                                    t = cell_tris[e]
                                    sx, sy, sz = vx - cell_spheres[e, 0], vy - cell_spheres[e, 1], vz - cell_spheres[e, 2]
                                    if (np.sqrt(sx * sx + sy * sy + sz * sz) - cell_spheres[e, 3] - margin >= best and
                                            tri[t, 15] != 0.0):
                                        continue
                                    _, qx, qy, qz = closest_point(tri, t, vx, vy, vz)
                                    d = np.sqrt((vx - qx) ** 2 + (vy - qy) ** 2 + (vz - qz) ** 2)
                                    best = min(best, d) if d >= 0.0 else 0.0
                single = np.float32(best)
                out[i + (nx + 1) * (j + (ny + 1) * k)] = (np.nextafter(single, np.float32(-np.inf))
                                                          if single > best else single)
    return out
