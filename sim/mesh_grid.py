"""The static structure of the mesh colliders, built once per scene: per-triangle planes, pseudo-normals and a
uniform grid of triangles (sim.kernels.mesh_collisions reads it).

The cell is the mesh's mean edge (CELL_EDGES), grown where the grid would pass its budget of cells
(CELLS_PER_TRIANGLE a triangle, at least MIN_CELL_BUDGET, at most MAX_CELLS), so a cell holds a few triangles
whatever the mesh's size and a mass's query costs the same at 1k or 300k triangles. Empty cells are
sorted once into outside and (for a closed mesh) inside, by a flood fill from the grid's border and one
winding number per enclosed region, and each learns how many rings of empty cells lie about it (empty_rings).
Each corner of the grid learns its distance to the mesh, up to a cell (corner_distances). The per-triangle
tables are numba loops (sim.kernels.mesh_build) with the arithmetic of the numpy they replaced.
"""
from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np
from numba import njit

from sim.kernels.mesh_build import (edge_lengths, half_edge_twins, morton_codes, plane_rows, reordered_twins,
                                    triangle_boxes, triangle_rows, triangle_spheres, triple_products,
                                    winding_numbers)
from sim.kernels.mesh_collisions import INSIDE, NEAR, OCCUPIED, OUTSIDE, TRI_COLUMNS, MeshArgs
from sim.kernels.mesh_nearest import corner_distances
from sim.kernels.mesh_query import EMPTY_MAX
from sim.kernels.mesh_standoff import standoff_bound
from sim.mesh_topology import capped_holes, pseudo_normals, shared_vertices

MAX_CELLS = 1 << 22  # per mesh: 4M cells, 56 MB of tables at most
# ... and at most CELLS_PER_TRIANGLE a triangle, or MIN_CELL_BUDGET. A run pays for every cell of the build's
# passes (the flood fill, the empty rings, the corner distances) and for the memory they touch the first
# time; the queries pay for the triangles a cell holds. Over a 300k-triangle rock the pass took the same time
# with 0.9M cells as with 3.3M, and `clothsim simulate` over igea (269k) built in 0.67-0.70 s against 1.02-1.04.
# Over an 895k-triangle rock 0.6M cells cost the drape 12 % (2.35M are its own): there the cap is 3.6M.
CELLS_PER_TRIANGLE = 4
MIN_CELL_BUDGET = 1 << 20
CELL_EDGES = 1.0  # cell size in mean triangle edges: about 8 triangles a query whatever the mesh's size


@dataclass(frozen=True, eq=False)
class MeshCollider:
    """One mesh of the scene in world space, with its grid."""
    vertices: np.ndarray  # (V, 3) float64, the file's (coincident ones made one where that closes it)
    triangles: np.ndarray  # (T, 3) int64, in the file's order (faces wound against the rest turned)
    cap_vertices: np.ndarray  # (K, 3) the centres of the caps on a scan's small holes (mesh_topology.capped_holes)
    sorted_triangles: np.ndarray  # (S, 3) the solver's: the file's and the caps' (whose vertices follow the file's),
    #                              in spatial_order: the rows of tri and of the grid's lists
    friction: float
    closed: bool  # every edge has two faces, wound alike (with the caps): it has an inside
    tri: np.ndarray  # (S, TRI_COLUMNS)
    vertex_normals: np.ndarray  # (V + K, 3)
    edge_normals: np.ndarray  # (S, 9)
    lo: np.ndarray  # (3,)
    cell: float
    dims: np.ndarray  # (3,) int64
    cell_start: np.ndarray  # (C + 1,)
    cell_tris: np.ndarray  # (E,)
    cell_state: np.ndarray  # (C,) int8
    cell_empty: np.ndarray  # (C,) int8 empty_rings
    corner_dist: np.ndarray  # ((nx + 1) (ny + 1) (nz + 1),) float32 corner_distances, rounded down
    cell_planes: np.ndarray  # (E, 4) float32 (cell_planes), built with the grid: shared by every simulator
    cell_spheres: np.ndarray  # (E, 4) float32 (cell_spheres)

    @property
    def num_solver_triangles(self) -> int:
        return self.tri.shape[0]

    def inside(self, points: np.ndarray, budget: int = 20_000_000) -> np.ndarray:
        """(N,) bool: which points lie inside the mesh (none for an open one). A point in a cell wholly inside is
        (the kernels' _cell_state); one in a cell the surface passes through takes a winding number, where those
        points times the triangles stay within `budget` (else it counts as outside: about 0.5 s of work)."""
        points = np.asarray(points, dtype=np.float64)
        if not self.closed:
            return np.zeros(points.shape[0], dtype=bool)
        f = (points - self.lo) / self.cell
        on_grid = ((f >= 0.0) & (f < self.dims)).all(axis=1)
        i, j, k = np.where(on_grid[:, None], f, 0.0).astype(np.int64).T
        state = np.where(on_grid, self.cell_state[i + self.dims[0] * (j + self.dims[1] * k)], OUTSIDE)
        inside = state == INSIDE
        near = np.flatnonzero(state == OCCUPIED)
        if near.size and near.size * self.sorted_triangles.shape[0] <= budget:
            solver_vertices = np.ascontiguousarray(np.vstack([self.vertices, self.cap_vertices]))
            inside[near] = np.abs(winding_numbers(solver_vertices, self.sorted_triangles,
                                                  np.ascontiguousarray(points[near]))) > 0.5
        return inside


def triangle_table(vertices: np.ndarray, triangles: np.ndarray) -> np.ndarray:
    """(T, TRI_COLUMNS) each triangle's row of MeshArgs.tri (sim.kernels.mesh_build.triangle_rows)."""
    out = np.empty((triangles.shape[0], TRI_COLUMNS))
    triangle_rows(vertices, triangles, out)
    return out


@njit(cache=True)
def _bin(tri_lo, tri_hi, lo, h, dims):
    """Triangles into the cells their boxes overlap: (cell_start, cell_tris)."""
    nx, ny = dims[0], dims[1]
    cells = dims[0] * dims[1] * dims[2]
    counts = np.zeros(cells + 1, dtype=np.int64)
    ranges = np.empty((tri_lo.shape[0], 6), dtype=np.int64)
    for t in range(tri_lo.shape[0]):
        for c in range(3):
            ranges[t, 2 * c] = min(max(int(np.floor((tri_lo[t, c] - lo[c]) / h)), 0), dims[c] - 1)
            ranges[t, 2 * c + 1] = min(max(int(np.floor((tri_hi[t, c] - lo[c]) / h)), 0), dims[c] - 1)
        for k in range(ranges[t, 4], ranges[t, 5] + 1):
            for j in range(ranges[t, 2], ranges[t, 3] + 1):
                for i in range(ranges[t, 0], ranges[t, 1] + 1):
                    counts[i + nx * (j + ny * k) + 1] += 1
    start = np.cumsum(counts)
    fill = start[:-1].copy()
    out = np.empty(start[-1], dtype=np.int64)
    for t in range(tri_lo.shape[0]):
        for k in range(ranges[t, 4], ranges[t, 5] + 1):
            for j in range(ranges[t, 2], ranges[t, 3] + 1):
                for i in range(ranges[t, 0], ranges[t, 1] + 1):
                    c = i + nx * (j + ny * k)
                    out[fill[c]] = t
                    fill[c] += 1
    return start, out


@njit(cache=True)
def _regions(occupied, dims):
    """Label 6-connected regions of empty cells; region 0 touches the border (outside). -1: occupied. Returns
    (label, seeds): seeds[r - 1] is region r's first cell. The queue keeps each cell's i, j, k beside it:
    recovering them from the index took two divisions a cell."""
    nx, ny, nz = dims[0], dims[1], dims[2]
    label = np.full(occupied.size, -1, dtype=np.int64)
    queue = np.empty((occupied.size, 3), dtype=np.int32)
    seeds = []
    regions = 0
    for sk in range(nz):
        for sj in range(ny):
            for si in range(nx):
                seed = si + nx * (sj + ny * sk)
                if occupied[seed] or label[seed] >= 0:
                    continue
                border = si == 0 or sj == 0 or sk == 0 or si == nx - 1 or sj == ny - 1 or sk == nz - 1
                region = 0 if border else regions + 1
                if not border:
                    regions += 1
                    seeds.append(seed)
                label[seed] = region
                head, tail = 0, 1
                queue[0, 0], queue[0, 1], queue[0, 2] = si, sj, sk
                while head < tail:
                    i, j, k = queue[head, 0], queue[head, 1], queue[head, 2]
                    head += 1
                    for d in range(6):
                        a, b, e = i, j, k
                        if d == 0: a -= 1
                        elif d == 1: a += 1
                        elif d == 2: b -= 1
                        elif d == 3: b += 1
                        elif d == 4: e -= 1
                        else: e += 1
                        if a < 0 or b < 0 or e < 0 or a >= nx or b >= ny or e >= nz:
                            continue
                        n = a + nx * (b + ny * e)
                        if occupied[n] or label[n] >= 0:
                            continue
                        label[n] = region
                        queue[tail, 0], queue[tail, 1], queue[tail, 2] = a, b, e
                        tail += 1
    return label, np.array(seeds, dtype=np.int64)


@njit(cache=True)
def empty_rings(occupied, dims):
    """(C,) int8: each cell's chessboard distance, in cells, to the nearest occupied cell (0 for an occupied
    one, EMPTY_MAX at most; off the grid nothing lies): the cells within that distance less one are all empty.
    Two raster passes of the 26-neighbour chamfer, each taking the 13 neighbours it has already passed, give
    this distance exactly."""
    nx, ny, nz = dims[0], dims[1], dims[2]
    out = np.where(occupied, 0, EMPTY_MAX).astype(np.int8)
    steps = np.array([d % 3 - 1 + nx * (d // 3 % 3 - 1 + ny * (d // 9 - 1)) for d in range(13)])
    for sweep in (1, -1):
        for kk in range(nz):
            k = kk if sweep > 0 else nz - 1 - kk
            for jj in range(ny):
                j = jj if sweep > 0 else ny - 1 - jj
                for ii in range(nx):
                    i = ii if sweep > 0 else nx - 1 - ii
                    c = i + nx * (j + ny * k)
                    best = out[c]
                    if best == 0:
                        continue
                    if 0 < i < nx - 1 and 0 < j < ny - 1 and 0 < k < nz - 1:  # every neighbour on the grid
                        for d in range(13):  # the neighbours before this cell in the sweep's order
                            best = min(best, out[c + sweep * steps[d]] + 1)
                    else:
                        for d in range(13):
                            a, b, e = i + sweep * (d % 3 - 1), j + sweep * (d // 3 % 3 - 1), k + sweep * (d // 9 - 1)
                            if 0 <= a < nx and 0 <= b < ny and 0 <= e < nz:
                                best = min(best, out[a + nx * (b + ny * e)] + 1)
                    out[c] = best
    return out


def spatial_order(centroid) -> np.ndarray:
    """The order of triangles along a Morton (z-order) curve of their centroids, so that the rows the cloth's
    neighbouring masses read (the exact tests, the closest points) lie together in memory. On this shared
    2-core machine its gain was within the noise; it costs a sort at build time."""
    lo, span = centroid.min(0), np.maximum(np.ptp(centroid, 0), 1e-300)
    return np.argsort(morton_codes(centroid, lo, span), kind="stable")


def build_mesh(vertices, triangles, friction: float) -> MeshCollider:
    vertices = np.ascontiguousarray(vertices, dtype=np.float64)
    given = np.ascontiguousarray(triangles, dtype=np.int64)
    twins = half_edge_twins(given, vertices.shape[0])
    closed = bool((twins >= 0).all())
    if not closed:
        merged_vertices, merged, closed = shared_vertices(vertices, given)
        if merged is not given:  # merged or turned: the file's twins no longer apply
            vertices, given, twins = merged_vertices, merged, half_edge_twins(merged, merged_vertices.shape[0])
    file_vertices, file_triangles, caps = vertices, given, np.zeros((0, 3))
    capped = None if closed else capped_holes(vertices, given, twins)
    if capped is not None:  # the solver takes the caps too; the log, the render and the export the file's faces
        caps, vertices = capped[0], np.ascontiguousarray(np.vstack([vertices, capped[0]]))
        given = np.ascontiguousarray(np.vstack([given, capped[1]]))
        twins = half_edge_twins(given, vertices.shape[0])
        closed = bool((twins >= 0).all())
    spheres = triangle_spheres(vertices, given)  # centroid and radius
    order = spatial_order(np.ascontiguousarray(spheres[:, :3]))
    triangles, spheres = np.ascontiguousarray(given[order]), spheres[order]
    tri = triangle_table(vertices, triangles)
    normals = tri[:, 3:6]
    if closed and triple_products(vertices, triangles).sum() < 0:  # wound inwards: turn the normals so that
        normals *= -1.0  # they point out (crossings do not care)
    vertex_normals, edge_normals = (pseudo_normals(vertices, triangles, normals, reordered_twins(twins, order))
                                    if closed else
                                    (np.zeros_like(vertices), np.zeros((triangles.shape[0], 9))))
    tri_lo, tri_hi = triangle_boxes(vertices, triangles)
    edges = edge_lengths(vertices, triangles)
    extent = vertices.max(0) - vertices.min(0)
    size = max(float(extent.max()), 1e-9)
    cell = max(CELL_EDGES * float(edges.mean()), size * 1e-6)
    budget = min(MAX_CELLS, max(MIN_CELL_BUDGET, CELLS_PER_TRIANGLE * triangles.shape[0]))
    while np.prod(np.floor(extent / cell) + 3) > budget:
        cell *= 1.25
    lo = vertices.min(0) - cell  # one empty layer all round: the flood fill's outside
    dims = (np.floor(extent / cell).astype(np.int64) + 3)
    margin = 1e-6 * cell  # a path through an edge within BARY_EPS still finds the triangle's cell
    cell_start, cell_tris = _bin(tri_lo - margin, tri_hi + margin, lo, cell, dims)
    occupied = np.diff(cell_start) > 0
    state = np.where(occupied, OCCUPIED, OUTSIDE).astype(np.int8)
    if closed:  # each enclosed region is inside or not as a whole: its first cell's centre tells
        label, seeds = _regions(occupied, dims)
        if seeds.size:
            ijk = np.column_stack([seeds % dims[0], (seeds // dims[0]) % dims[1], seeds // (dims[0] * dims[1])])
            inside = np.abs(winding_numbers(vertices, triangles, lo + (ijk + 0.5) * cell)) > 0.5
            state[np.concatenate([[False, False], inside])[label + 1]] = INSIDE
    rings = empty_rings(occupied, dims)
    entry_spheres = cell_spheres(spheres, cell_tris)
    corners = corner_distances(tri, cell_start, cell_tris, entry_spheres, rings, lo, cell, dims,
                               plane_margin(vertices, cell))
    return MeshCollider(file_vertices, file_triangles, caps, triangles, float(friction), closed, tri, vertex_normals,
                        edge_normals, lo, cell, dims, cell_start, cell_tris, state, rings, corners,
                        cell_planes(tri, cell_tris), entry_spheres)


def cell_planes(tri, cell_tris) -> np.ndarray:
    """(E, 4) float32 unit normal and offset n . a of each cell entry's triangle, in cell order."""
    return plane_rows(tri)[cell_tris]


def cell_spheres(spheres, cell_tris) -> np.ndarray:
    """(E, 4) float32 centroid and radius of each cell entry's triangle (triangle_spheres), in cell order; the
    radius is rounded up and grown by a millionth, beyond the barycentric tolerance of the crossing test."""
    radius32 = np.nextafter((spheres[:, 3] * (1.0 + 1e-6)).astype(np.float32), np.float32(np.inf))
    return np.column_stack([spheres[:, :3].astype(np.float32), radius32])[cell_tris]


def plane_margin(vertices: np.ndarray, cell: float) -> float:
    """A bound, with room to spare, on |float32 distance - exact distance| for points within a cell of the
    mesh: each float32 term is off by 2^-24 of its size, the sizes bounded by the largest coordinate."""
    reach = float(np.abs(vertices).max()) + 2.0 * cell
    return 64.0 * 2.0 ** -24 * reach + 1e-12


def mesh_args(meshes, num_masses: int) -> MeshArgs:
    """The kernel's arguments for these MeshColliders (none: an empty set of the same types). The kernels only
    read the meshes' tables: a single mesh's own arrays go in as they are, so every simulator of a model shares
    them (concatenating 100k triangles' tables took 45 ms a simulator); each gets scratch of its own."""
    meshes = tuple(meshes)
    tri_offset = np.cumsum([0] + [m.num_solver_triangles for m in meshes])
    vertex_offset = np.cumsum([0] + [m.vertex_normals.shape[0] for m in meshes])
    cell_offset = np.cumsum([0] + [m.cell_state.size for m in meshes])
    entry_offset = np.cumsum([0] + [m.cell_tris.size for m in meshes])
    corner_offset = np.cumsum([0] + [m.corner_dist.size for m in meshes])

    def cat(arrays, shape, dtype):
        joined = arrays[0] if len(arrays) == 1 else np.concatenate(arrays) if arrays else np.zeros(shape, dtype)
        return np.ascontiguousarray(joined, dtype=dtype)

    def shifted(array, offset):  # indices into the concatenation: the first mesh's stay as they are
        return array if offset == 0 else array + offset

    starts = [shifted(m.cell_start[:-1], entry_offset[k]) for k, m in enumerate(meshes)] + [entry_offset[-1:]]
    n = num_masses if meshes else 1
    return MeshArgs(
        count=len(meshes),
        tri=cat([m.tri for m in meshes], (0, TRI_COLUMNS), np.float64),
        tri_vertices=cat([shifted(m.sorted_triangles, vertex_offset[k]) for k, m in enumerate(meshes)], (0, 3),
                         np.int64),
        vertex_normals=cat([m.vertex_normals for m in meshes], (0, 3), np.float64),
        edge_normals=cat([m.edge_normals for m in meshes], (0, 9), np.float64),
        lo=cat([m.lo[None] for m in meshes], (0, 3), np.float64),
        cell=np.array([m.cell for m in meshes], dtype=np.float64),
        dims=cat([m.dims[None] for m in meshes], (0, 3), np.int64),
        cell_offset=np.ascontiguousarray(cell_offset[:-1], dtype=np.int64),
        cell_start=np.ascontiguousarray(meshes[0].cell_start if len(meshes) == 1 else np.concatenate(starts),
                                        dtype=np.int64),
        cell_tris=cat([shifted(m.cell_tris, tri_offset[k]) for k, m in enumerate(meshes)], (0,), np.int64),
        cell_planes=cat([m.cell_planes for m in meshes], (0, 4), np.float32),
        cell_spheres=cat([m.cell_spheres for m in meshes], (0, 4), np.float32),
        margin=np.array([plane_margin(m.vertices, m.cell) for m in meshes], dtype=np.float64),
        standoff=np.array([standoff_bound(m.lo, m.cell, m.dims) for m in meshes], dtype=np.float64),
        cell_state=cat([m.cell_state for m in meshes], (0,), np.int8),
        cell_empty=cat([m.cell_empty for m in meshes], (0,), np.int8),
        corner_dist=cat([m.corner_dist for m in meshes], (0,), np.float32),
        corner_offset=np.ascontiguousarray(corner_offset[:-1], dtype=np.int64),
        bounds=cat([np.concatenate([m.vertices.min(0), m.vertices.max(0)])[None] for m in meshes], (0, 6),
                   np.float64),
        friction=np.array([m.friction for m in meshes], dtype=np.float64),
        closed=np.array([m.closed for m in meshes], dtype=np.bool_),
        after=np.zeros((n, 3)),
        clear=np.full((len(meshes), n, 4), -1.0),
        near_count=np.zeros((len(meshes), n), dtype=np.int64),
        near=np.zeros((len(meshes), n, NEAR), dtype=np.int64),
        inner=np.full((len(meshes), n, 4), -1.0),
        first=np.ones(1, dtype=np.bool_),
        scratch=np.zeros((numba.config.NUMBA_NUM_THREADS, 6 + NEAR)))
