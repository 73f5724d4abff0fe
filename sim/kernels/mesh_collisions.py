"""Triangle-mesh collisions: the reference's plane rule, extended to the triangles a mass's path crosses.

Per free mass, after the planes and spheres, for each mesh in the scene's order:
- the path from the mass's last position to its new one is tested against the triangles of the grid cells it
  spans; at the first triangle it crosses, the mass goes to that triangle's plane, SURFACE_OFFSET back on the
  side it came from, then friction, in the plane's own arithmetic (a floor of two triangles is the `plane`
  scene). The corrected path is tested again, for the next triangle at a concave fold (MAX_CROSSINGS times,
  then the mass stays where it was): open meshes work from both sides and nothing tunnels at any speed;
- the stretch limit moves masses after this pass, and sim.kernels.mesh_hold then undoes any of its moves
  that cross a triangle and sets `after` to where each mass ends the substep. Where something else moved a
  mass since (a moving mesh's frame changes), the path also starts where the last pass left it (`after`): a
  mass pulled through a triangle is treated as coming from that side;
- a closed mesh knows its inside by angle-weighted pseudo-normals (Baerentzen and Aanaes 2005): a mass in a
  grid cell that lies wholly inside, or, on the first pass, any mass inside, goes out to the nearest surface
  point.
The grid (sim.mesh_grid) is built once; a cell lists the triangles whose bounding box overlaps it, and a
float32 copy of their planes in cell order rules most of them out before the exact float64 test. A query that
finds nothing leaves, per mass and mesh, a ball (`clear`) about the mass that holds no point of any triangle:
while the paths stay inside it the next passes skip the query (most draped masses between two contacts). Its
radius bounds from below the distance to each triangle of the cells the query read (the larger of the distance
to its plane and to its bounding sphere: a plane alone passes close by wherever the surface curves) and to the
faces of the box those cells fill. A mass that crossed the mesh and moves slowly gets a ball too, listing the
few triangles within it (sim.kernels.mesh_query.gather_near): while its paths stay inside, only those are
tested. Where the list answers that the path crosses nothing, an inner ball about the mass that no listed
triangle's plane reaches skips even those tests while the paths stay inside it (a mass sliding over a rock
crossed it about one substep in sixteen). A ball whose cells hold no INSIDE cell is marked when it is made
(near_count -1 for a clear ball, -1 - count for a listing one: ball_list), so that the masses inside it, and the
inner balls of a listing one, skip the cell-state reads. Where the grid's corners put the mesh farther from a
path's end than its start is (sim.kernels.mesh_query.distance_bound), the path is answered without the grid.
A ball is a fact about the mesh in its own frame, valid for every later pass.
A mass reads and writes only its own rows, so the pass runs in shares of the masses on the substep loop's
threads (collide_meshes_shared) with the bytes of one thread.
"""
from typing import NamedTuple

import numpy as np
from numba import njit, prange

from sim.kernels.mesh_nearest import push_out
from sim.kernels.mesh_standoff import keep_off, keep_off_listed
from sim.kernels.mesh_query import (NEAR, TIE, TRI_COLUMNS, cells_about, distance_bound, first_crossing, gather_near,
                                    grid_arrays, listed_crossing)
from sim.kernels.surface import SURFACE_OFFSET

__all__ = ["MeshArgs", "collide_meshes", "collide_meshes_shared", "INSIDE", "OCCUPIED", "OUTSIDE", "TRI_COLUMNS", "NEAR"]

MAX_CROSSINGS = 4  # corrections of one mass's path per mesh per substep before it is left where it was
SHARED_MIN_MASSES = 256  # below, the pass stays on one thread
BLOCKS = 4  # blocks of masses each thread's share takes in turn
MARK_CELLS = 64  # reaches_inside reads at most this many cells, and answers True for a larger box
OUTSIDE, INSIDE, OCCUPIED = 0, 1, 2  # cell states: empty and outside, empty and inside a closed mesh, has triangles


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
    standoff: np.ndarray  # (M,) no triangle's float32 standoff in the grid is larger (sim.kernels.mesh_standoff)
    cell_state: np.ndarray  # (C,) int8 OUTSIDE / INSIDE / OCCUPIED
    cell_empty: np.ndarray  # (C,) int8 chessboard distance in cells to the nearest occupied cell (0: occupied)
    corner_dist: np.ndarray  # (K,) float32 each grid corner's distance to its mesh, up to a cell (a lower bound)
    corner_offset: np.ndarray  # (M,) int64 first corner of the mesh in corner_dist
    bounds: np.ndarray  # (M, 6) the mesh's box: min xyz, max xyz
    friction: np.ndarray  # (M,)
    closed: np.ndarray  # (M,) bool
    after: np.ndarray  # (N, 3) scratch: where the last pass left each mass
    clear: np.ndarray  # (M, N, 4) scratch: a point and a radius about it that holds no point of a triangle...
    near_count: np.ndarray  # (M, N) int64 ... but these many, listed in near (0: a clear ball); -1 - count for
    #                         a ball that no INSIDE cell reaches (ball_list)
    near: np.ndarray  # (M, N, NEAR) int64 global triangle indices
    inner: np.ndarray  # (M, N, 4) scratch: a point and radius within a listing ball that no listed plane reaches
    first: np.ndarray  # (1,) bool: the next pass is the first (after holds nothing yet)
    scratch: np.ndarray  # (threads, 6 + NEAR): a share's point, normal and distances (a pass allocates nothing)


@njit(cache=True, inline="always")
def _cell_state(cell_state, g, m, px, py, pz):
    _, _, _, _, _, lo, cell, dims, cell_offset, _, _, _, _ = g
    h = cell[m]
    nx, ny, nz = dims[m, 0], dims[m, 1], dims[m, 2]
    fi, fj, fk = (px - lo[m, 0]) / h, (py - lo[m, 1]) / h, (pz - lo[m, 2]) / h
    if not (fi >= 0.0 and fi < nx and fj >= 0.0 and fj < ny and fk >= 0.0 and fk < nz):
        return OUTSIDE
    return cell_state[cell_offset[m] + int(fi) + nx * (int(fj) + ny * int(fk))]


@njit(cache=True, inline="always")
def reaches_inside(cell_state, g, m, cx, cy, cz, r):
    """Whether _cell_state may say INSIDE for a point within r of c. A cell index along an axis is monotone in
    the coordinate, so the cells of the ball's box hold every such point. Callers pad r by the margin, far
    beyond the rounding of an in-ball test and of a product by 1 / h where _cell_state divides by h."""
    _, _, _, _, _, lo, cell, dims, cell_offset, _, _, _, _ = g
    nx, ny = dims[m, 0], dims[m, 1]
    i0, i1, j0, j1, k0, k1 = cells_about(lo, cell, dims, m, cx, cy, cz, r)
    if (i1 - i0 + 1) * (j1 - j0 + 1) * (k1 - k0 + 1) > MARK_CELLS:
        return True  # a ball grown over many empty rings: not worth reading them all, so it is not marked
    for k in range(k0, k1 + 1):
        for j in range(j0, j1 + 1):
            for i in range(i0, i1 + 1):
                if cell_state[cell_offset[m] + i + nx * (j + ny * k)] == INSIDE:
                    return True
    return False


@njit(cache=True, inline="always")
def overlaps(b, m, sx, sy, sz, xx, xy, xz, pad):
    """Whether the box of s and x comes within pad of mesh m's box b[m]."""
    return not (max(sx, xx) < b[m, 0] - pad or min(sx, xx) > b[m, 3] + pad or
                max(sy, xy) < b[m, 1] - pad or min(sy, xy) > b[m, 4] + pad or
                max(sz, xz) < b[m, 2] - pad or min(sz, xz) > b[m, 5] + pad)


@njit(cache=True, inline="always")
def in_ball(cx, cy, cz, r2, px, py, pz):
    return (px - cx) ** 2 + (py - cy) ** 2 + (pz - cz) ** 2 < r2


@njit(cache=True, inline="always")
def ball_list(code):
    """MeshArgs.near_count's code: (the triangles a ball lists, whether it is marked: no INSIDE cell reaches it)."""
    return (code, False) if code >= 0 else (-code - 1, True)


@njit(cache=True, inline="always")
def crossing_of(g, near, listed, ball, m, i, sx, sy, sz, xx, xy, xz):
    """first_crossing, answered from mass i's ball where it lists `listed` > 0 triangles and holds the path:
    (triangle, fraction, clearance, whether the grid was read); from the list, the clearance is that of the
    listed planes alone. Where the grid's corners put the mesh farther from x than s is, the path crosses
    nothing and the grid is not read (but counts as read: the clearance is the whole mesh's)."""
    cx, cy, cz, r2 = ball
    if listed > 0 and in_ball(cx, cy, cz, r2, sx, sy, sz) and in_ball(cx, cy, cz, r2, xx, xy, xz):
        t, f, room = listed_crossing(g[0], near, listed, m, i, sx, sy, sz, xx, xy, xz)
        if t != TIE:
            return t, f, room, False
    bound = distance_bound(g, m, xx, xy, xz)
    if bound > 0.0 and in_ball(xx, xy, xz, bound * bound, sx, sy, sz):
        return -1, 2.0, bound, True
    t, f, room = first_crossing(g, m, sx, sy, sz, xx, xy, xz)
    return t, f, max(room, bound), True


# _nrt=False: no reference counting (see sim.kernels.substeps, whose substep loops are compiled the same way):
# the inlined queries take the grid's arrays as arguments, and numba counted references to each (an atomic add
# and subtract per array per query, which it could not prune across their branches): 18 % of a 50x50 drape's
# substep over a 30k-triangle rock. The pass allocates nothing and every array it touches is held by the caller.
@njit(cache=True, fastmath=False, _nrt=False)
def mesh_range(x, x_last, pinned, contacts, i0, i1, first, count, after, clear, near_count, near, inner, bounds,
               closed, friction, cell_state, tri, cell_planes, cell_spheres, cell_start, cell_tris, lo, cell, dims,
               cell_offset, margin, standoff, cell_empty, corner_dist, corner_offset, vertex_normals, tri_vertices,
               edge_normals, point, normal, dist):
    """Every mesh on the free masses i0..i1-1 (see the module's docstring); contacts[i] = 1 where a mesh moved
    mass i. A mass reads and writes only its own rows: any split of the masses gives the same bytes. MeshArgs
    comes as its arrays, which a share on numba's threads can take; point and normal (3,) and dist (NEAR,) are
    scratch."""
    g = (tri, cell_planes, cell_spheres, cell_start, cell_tris, lo, cell, dims, cell_offset, margin, cell_empty,
         corner_dist, corner_offset)
    normals = (vertex_normals, tri_vertices, edge_normals)
    for i in range(i0, i1):
        if pinned[i]:
            continue
        for m in range(count):
            pad = cell[m]
            xx, xy, xz = x[i, 0], x[i, 1], x[i, 2]
            sx, sy, sz = x_last[i, 0], x_last[i, 1], x_last[i, 2]
            ax, ay, az = after[i, 0], after[i, 1], after[i, 2]
            moved = not first and (ax != sx or ay != sy or az != sz)
            if not (overlaps(bounds, m, sx, sy, sz, xx, xy, xz, pad) or
                    (moved and overlaps(bounds, m, ax, ay, az, xx, xy, xz, pad))):
                continue
            cx, cy, cz, radius = clear[m, i, 0], clear[m, i, 1], clear[m, i, 2], clear[m, i, 3]
            listed, marked = 0, False  # the ball's list and mark (ball_list), where it holds every point of the paths
            if not first and radius > 0.0:
                r2 = max((xx - cx) ** 2 + (xy - cy) ** 2 + (xz - cz) ** 2,
                         (sx - cx) ** 2 + (sy - cy) ** 2 + (sz - cz) ** 2)
                if moved:  # (rarely: a is s otherwise, and a third distance a mass cost 3-7 % of the pass)
                    r2 = max(r2, (ax - cx) ** 2 + (ay - cy) ** 2 + (az - cz) ** 2)
                if r2 < radius * radius:
                    listed, marked = ball_list(near_count[m, i])
                    held = listed == 0  # a clear ball: no crossing
                    inset = radius - standoff[m]  # x is farther than any standoff from the mesh inside this
                    off = held and inset > 0.0 and r2 < inset * inset
                    if not held and inner[m, i, 3] > 0.0:  # or an inner ball: no listed plane comes near
                        jx, jy, jz, jr = inner[m, i, 0], inner[m, i, 1], inner[m, i, 2], inner[m, i, 3]
                        j2 = max((xx - jx) ** 2 + (xy - jy) ** 2 + (xz - jz) ** 2,
                                 (sx - jx) ** 2 + (sy - jy) ** 2 + (sz - jz) ** 2)
                        if moved:
                            j2 = max(j2, (ax - jx) ** 2 + (ay - jy) ** 2 + (az - jz) ** 2)
                        held = j2 < jr * jr
                        inset = jr - standoff[m]
                        off = held and inset > 0.0 and j2 < inset * inset
                    if held:  # (only an unmarked clear ball may reach an INSIDE cell)
                        if (listed == 0 and not marked and closed[m] and
                                _cell_state(cell_state, g, m, xx, xy, xz) == INSIDE):
                            if push_out(g, normals, m, x, i, point, normal):
                                contacts[i] = 1
                        elif not off:  # near the ball's edge, maybe nearer the mesh than float32 can tell
                            x[i, 0], x[i, 1], x[i, 2], _ = keep_off(g, m, standoff[m], sx, sy, sz, xx, xy, xz)
                        continue
            if listed == 0:
                clear[m, i, 3] = -1.0
            ball = (cx, cy, cz, radius * radius)
            read_grid = crossed = False
            settled = False  # x is the centre of a ball just made that reaches no INSIDE cell
            if moved:
                t, _, _, grid = crossing_of(g, near, listed, ball, m, i, ax, ay, az, sx, sy, sz)
                read_grid |= grid
                if t >= 0:
                    sx, sy, sz = ax, ay, az  # the stretch limit pulled it through: it came from where the pass left it
            keep = 1.0 - friction[m]
            near_surface = in_list = False  # x may be nearer the mesh than its standoff (keep_off); the list
            #                                 holds every triangle that near
            for crossing in range(MAX_CROSSINGS + 1):  # one call site of the (inlined) query: a shorter compile
                t, _, room, grid = crossing_of(g, near, listed, ball, m, i, sx, sy, sz, xx, xy, xz)
                read_grid |= grid
                if t < 0:
                    near_surface = room < standoff[m]  # (from the list, the listing ball's edge too: below)
                    if grid and crossing == 0 and room > 0.0:
                        clear[m, i, 0], clear[m, i, 1], clear[m, i, 2], clear[m, i, 3] = xx, xy, xz, room
                        unmarked = closed[m] and reaches_inside(cell_state, g, m, xx, xy, xz, room + margin[m])
                        near_count[m, i] = 0 if unmarked else -1
                        settled = not unmarked
                    elif not grid:  # the list answered: the ball about x that no listed plane reaches, in its ball
                        edge = radius - np.sqrt((xx - cx) ** 2 + (xy - cy) ** 2 + (xz - cz) ** 2)
                        near_surface = min(room, edge) < standoff[m]
                        in_list = edge >= standoff[m]  # every triangle within a standoff of x is listed
                        room = min(room, edge) - margin[m]
                        if not (closed[m] and not marked and
                                reaches_inside(cell_state, g, m, xx, xy, xz, room + margin[m])):
                            inner[m, i, 0], inner[m, i, 1], inner[m, i, 2], inner[m, i, 3] = xx, xy, xz, room
                            settled = True
                    break
                if crossing == MAX_CROSSINGS:
                    xx, xy, xz = sx, sy, sz  # a fold it cannot be placed in: it stays on its side
                    near_surface = True
                    break
                px, py, pz, nx, ny, nz = tri[t, 0], tri[t, 1], tri[t, 2], tri[t, 3], tri[t, 4], tri[t, 5]
                d_now = (xx - px) * nx + (xy - py) * ny + (xz - pz) * nz
                d_last = (sx - px) * nx + (sy - py) * ny + (sz - pz) * nz
                side = 1.0 if d_last >= 0.0 else -1.0
                xx = sx + keep * (xx - d_now * nx + side * SURFACE_OFFSET * nx - sx)
                xy = sy + keep * (xy - d_now * ny + side * SURFACE_OFFSET * ny - sy)
                xz = sz + keep * (xz - d_now * nz + side * SURFACE_OFFSET * nz - sz)
                contacts[i] = 1
                crossed = True
            if near_surface:
                if in_list:
                    xx, xy, xz, nudged = keep_off_listed(tri, near, listed, m, i, sx, sy, sz, xx, xy, xz)
                else:
                    xx, xy, xz, nudged = keep_off(g, m, standoff[m], sx, sy, sz, xx, xy, xz)
                settled = settled and not nudged
            x[i, 0], x[i, 1], x[i, 2] = xx, xy, xz
            if crossed and read_grid:  # resting on the mesh: list the triangles about it for the next passes
                listed, room = gather_near(g, m, xx, xy, xz, near[m, i], dist)
                if room > 0.0:
                    clear[m, i, 0], clear[m, i, 1], clear[m, i, 2], clear[m, i, 3] = xx, xy, xz, room
                    unmarked = closed[m] and reaches_inside(cell_state, g, m, xx, xy, xz, room + margin[m])
                    near_count[m, i] = listed if unmarked else -1 - listed  # (its inner balls lie inside it)
                    inner[m, i, 3] = -1.0  # it was inside the old ball
                else:  # near[m, i] no longer holds the old ball's list: that ball goes too (the new point is
                    clear[m, i, 3] = -1.0  # outside it whenever no ball fits here, so no path reaches it)
            if closed[m] and (first or not settled):  # (the first pass looks in OCCUPIED cells too)
                state = _cell_state(cell_state, g, m, xx, xy, xz)
                if state == INSIDE or (first and state == OCCUPIED):
                    if push_out(g, normals, m, x, i, point, normal):
                        contacts[i] = 1
    for i in range(i0, i1):
        after[i, 0], after[i, 1], after[i, 2] = x[i, 0], x[i, 1], x[i, 2]


@njit(cache=True, inline="always")
def collide_meshes_shared(x, x_last, pinned, args, contacts, chunks):
    """mesh_range over every mass, in `chunks` threads' shares where this is inlined into a parallel function
    (each share BLOCKS blocks of masses taken in turn, so that no thread gets the whole contact region; one
    thread takes every mass in one call)."""
    n = x.shape[0]
    shares = min(chunks, args.scratch.shape[0]) if n >= SHARED_MIN_MASSES else 1  # a scratch row a share
    blocks = BLOCKS * shares if shares > 1 else 1
    first, count, after, clear, near_count, near, inner = (args.first[0], args.count, args.after, args.clear,
                                                           args.near_count, args.near, args.inner)
    bounds, closed, friction, cell_state = args.bounds, args.closed, args.friction, args.cell_state
    (tri, cell_planes, cell_spheres, cell_start, cell_tris, lo, cell, dims, cell_offset, margin, cell_empty,
     corner_dist, corner_offset) = grid_arrays(args)
    vertex_normals, tri_vertices, edge_normals = args.vertex_normals, args.tri_vertices, args.edge_normals
    scratch, standoff = args.scratch, args.standoff
    for part in prange(shares):
        point, normal, dist = scratch[part, 0:3], scratch[part, 3:6], scratch[part, 6:]
        for b in range(part, blocks, shares):
            mesh_range(x=x, x_last=x_last, pinned=pinned, contacts=contacts, i0=n * b // blocks,
                       i1=n * (b + 1) // blocks, first=first, count=count, after=after, clear=clear,
                       near_count=near_count, near=near, inner=inner, bounds=bounds, closed=closed, friction=friction,
                       cell_state=cell_state, tri=tri, cell_planes=cell_planes, cell_spheres=cell_spheres,
                       cell_start=cell_start, cell_tris=cell_tris, lo=lo, cell=cell, dims=dims,
                       cell_offset=cell_offset, margin=margin, standoff=standoff, cell_empty=cell_empty,
                       corner_dist=corner_dist, corner_offset=corner_offset, vertex_normals=vertex_normals,
                       tri_vertices=tri_vertices, edge_normals=edge_normals, point=point, normal=normal, dist=dist)
    args.first[0] = False


@njit(cache=True)
def collide_meshes(x, x_last, pinned, args, contacts):
    """collide_meshes_shared on one thread."""
    collide_meshes_shared(x, x_last, pinned, args, contacts, 1)
