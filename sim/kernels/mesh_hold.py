"""The stretch limit may not pull a mass through a mesh.

The substep's order is the reference's: collisions, then the stretch limit. Near a sharp feature of a mesh
(a crown, an ear, a table's rim) the limit pulls a mass that the mesh pass had just placed on the surface
back through it, and the frame is logged with that mass inside: a few per frame, up to a couple of
millimetres deep, on a 100k-triangle scan. So after the limit, each mass it moved is tested on its way from
where the mesh pass left it (`after`) to where the limit put it. Where that move crosses a triangle, the mass
goes to the triangle's plane, SURFACE_OFFSET back on the side it came from, without friction (the limit's
move is a correction, not a slide along the surface); the corrected move is tested again, as in the pass
(MAX_CROSSINGS times, then the mass goes back to where the pass left it).

`after` then holds where each mass ends the substep, so the next pass starts every path at the mass's last
position. Planes and spheres keep the reference's rule: a `plane` scene and a floor of two triangles give the
same trajectory wherever the limit does not pull a mass through the floor.
"""
import numpy as np
from numba import njit

from sim.kernels.mesh_collisions import MAX_CROSSINGS, ball_list, crossing_of, in_ball, overlaps
from sim.kernels.mesh_query import grid_arrays
from sim.kernels.mesh_standoff import keep_off
from sim.kernels.surface import SURFACE_OFFSET


@njit(cache=True, fastmath=False, _nrt=False)  # no reference counts: see mesh_collisions.mesh_range
def hold_range(x, pinned, i0, i1, count, after, clear, near_count, near, inner, bounds, tri, cell_planes, cell_spheres,
               cell_start, cell_tris, lo, cell, dims, cell_offset, margin, standoff, cell_empty, corner_dist,
               corner_offset):
    """Masses i0..i1-1 (see the module's docstring). Returns how many it moved."""
    g = (tri, cell_planes, cell_spheres, cell_start, cell_tris, lo, cell, dims, cell_offset, margin, cell_empty,
         corner_dist, corner_offset)
    held = 0
    for i in range(i0, i1):
        sx, sy, sz = after[i, 0], after[i, 1], after[i, 2]
        xx, xy, xz = x[i, 0], x[i, 1], x[i, 2]
        if pinned[i] or (sx == xx and sy == xy and sz == xz):
            continue  # the limit left it where the pass did
        moved = False
        for m in range(count):
            if not overlaps(bounds, m, sx, sy, sz, xx, xy, xz, cell[m]):
                continue
            cx, cy, cz, radius = clear[m, i, 0], clear[m, i, 1], clear[m, i, 2], clear[m, i, 3]
            r2 = radius * radius
            listed = ball_list(near_count[m, i])[0] if radius > 0.0 else 0
            reach = standoff[m]
            jx, jy, jz, jr = inner[m, i, 0], inner[m, i, 1], inner[m, i, 2], inner[m, i, 3]
            if (radius > 0.0 and listed == 0 and in_ball(cx, cy, cz, r2, sx, sy, sz)
                    and in_ball(cx, cy, cz, r2, xx, xy, xz)):
                hx, hy, hz, hr = cx, cy, cz, radius  # the move lies in a ball that holds no point of the mesh
            elif jr > 0.0 and in_ball(jx, jy, jz, jr * jr, sx, sy, sz) and in_ball(jx, jy, jz, jr * jr, xx, xy, xz):
                hx, hy, hz, hr = jx, jy, jz, jr  # or in an inner ball, which holds none either
            else:
                hx, hy, hz, hr = 0.0, 0.0, 0.0, 0.0
            if hr > 0.0:  # x maybe nearer the mesh than float32 can tell, near the ball's edge
                inset = hr - reach
                if not (inset > 0.0 and in_ball(hx, hy, hz, inset * inset, xx, xy, xz)):
                    xx, xy, xz, nudged = keep_off(g, m, reach, sx, sy, sz, xx, xy, xz)
                    moved |= nudged
                continue
            ball = (cx, cy, cz, r2)
            near_surface = True  # x may be nearer the mesh than its standoff: unknown where it goes back
            for attempt in range(MAX_CROSSINGS + 1):  # one call site of the (inlined) query: half the compile
                t, _, room, grid = crossing_of(g, near, listed, ball, m, i, sx, sy, sz, xx, xy, xz)
                if t < 0:  # the query's clearance about x; from the list, within its ball
                    edge = np.inf if grid else radius - np.sqrt((xx - cx) ** 2 + (xy - cy) ** 2 + (xz - cz) ** 2)
                    near_surface = min(room, edge) < reach
                    break
                if attempt == MAX_CROSSINGS:  # a fold it cannot be placed in: back where the pass left it
                    xx, xy, xz = sx, sy, sz
                    break
                px, py, pz, nx, ny, nz = tri[t, 0], tri[t, 1], tri[t, 2], tri[t, 3], tri[t, 4], tri[t, 5]
                d_now = (xx - px) * nx + (xy - py) * ny + (xz - pz) * nz
                d_last = (sx - px) * nx + (sy - py) * ny + (sz - pz) * nz
                side = 1.0 if d_last >= 0.0 else -1.0
                xx = xx - d_now * nx + side * SURFACE_OFFSET * nx
                xy = xy - d_now * ny + side * SURFACE_OFFSET * ny
                xz = xz - d_now * nz + side * SURFACE_OFFSET * nz
                moved = True
            if near_surface:
                xx, xy, xz, nudged = keep_off(g, m, reach, sx, sy, sz, xx, xy, xz)
                moved |= nudged
        if moved:
            x[i, 0], x[i, 1], x[i, 2] = xx, xy, xz
            held += 1
        after[i, 0], after[i, 1], after[i, 2] = x[i, 0], x[i, 1], x[i, 2]  # the others are there already
    return held


@njit(cache=True, inline="always")
def hold_meshes(x, pinned, args):
    """hold_range over every mass and every mesh of MeshArgs `args` (on one thread: the limit moves few
    masses). Returns how many it moved."""
    if args.count == 0:
        return 0
    (tri, cell_planes, cell_spheres, cell_start, cell_tris, lo, cell, dims, cell_offset, margin, cell_empty,
     corner_dist, corner_offset) = grid_arrays(args)
    return hold_range(x=x, pinned=pinned, i0=0, i1=x.shape[0], count=args.count, after=args.after,
                      clear=args.clear, near_count=args.near_count, near=args.near, inner=args.inner,
                      bounds=args.bounds, tri=tri,
                      cell_planes=cell_planes, cell_spheres=cell_spheres, cell_start=cell_start,
                      cell_tris=cell_tris, lo=lo, cell=cell, dims=dims, cell_offset=cell_offset, margin=margin,
                      standoff=args.standoff, cell_empty=cell_empty, corner_dist=corner_dist,
                      corner_offset=corner_offset)
