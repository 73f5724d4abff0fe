"""The log keeps float32 positions, so a mass left a few nanometres from a triangle may be logged on its other side.

The plane rule lets a mass come arbitrarily near a surface without crossing it: one sliding into a concave part
closes the gap a little every substep, and friction moves a crossing mass only part of the way back to
SURFACE_OFFSET. Over 3 s drapes of public scans, masses rested 5 to 60 nm from the surface, and rounded to
float32 (0.06 um apart at 0.5 m) one of them read as inside the igea scan (closed) and the ogre and the beast
(open, by winding number) in some frames, though the solver had it outside.

So where a pass leaves a mass nearer a triangle than float32 could resolve, it is moved along that triangle's
normal to that distance, on its own side: `standoff_of` is 8 times what rounding the mass's coordinates and the
triangle's corners to float32 could shift the distance by (at most 2.4 um about the origin's metre, far inside
the reference's SURFACE_OFFSET of 0.1 mm). For a floor at y = 0 it is below any height above it, so a floor of
two triangles keeps the `plane` scene's trajectory bit for bit.

Each mesh has a bound (MeshArgs.standoff) on every triangle's standoff within its grid: a path whose clearance
reaches that far needs no test. The answer is a function of the mass's position alone, whichever of the pass's
shortcuts found the clearance: the nearest triangle within its standoff (the lowest index on a tie). Where the
move would cross another triangle (a mass wedged in a crease, near both faces), the mass stays: moving off one
face put a mass of a drape over the ogre scan 4 mm behind the other within three frames.
"""
import numpy as np
from numba import njit

from sim.kernels.mesh_nearest import closest_point
from sim.kernels.mesh_query import cells_about, first_crossing, listed_crossing

STANDOFF_ROUNDING = 2.0 ** -23  # 2 times float32's rounding of a value (2^-24 of its size)


def standoff_bound(lo: np.ndarray, cell: float, dims: np.ndarray) -> float:
    """A bound on standoff_of for any point in a mesh's grid and any of its triangles (|n_k| <= 1)."""
    far = np.maximum(np.abs(lo), np.abs(lo + dims * cell))
    return float(STANDOFF_ROUNDING * 2.0 * far.sum())


@njit(cache=True, inline="always")
def standoff_of(tri, t, px, py, pz):
    """How near triangle t a point p may lie before rounding p and t's corners to float32 could take p across."""
    mx = max(abs(tri[t, 0]), abs(tri[t, 0] + tri[t, 6]), abs(tri[t, 0] + tri[t, 9]))
    my = max(abs(tri[t, 1]), abs(tri[t, 1] + tri[t, 7]), abs(tri[t, 1] + tri[t, 10]))
    mz = max(abs(tri[t, 2]), abs(tri[t, 2] + tri[t, 8]), abs(tri[t, 2] + tri[t, 11]))
    return STANDOFF_ROUNDING * (abs(tri[t, 3]) * (abs(px) + mx) + abs(tri[t, 4]) * (abs(py) + my) +
                                abs(tri[t, 5]) * (abs(pz) + mz))


@njit(cache=True, inline="always")
def _nearer(tri, t, px, py, pz, best_t, best_d, best_plane, best_eps):
    """The running choice of keep_off with triangle t considered."""
    plane = (px - tri[t, 0]) * tri[t, 3] + (py - tri[t, 1]) * tri[t, 4] + (pz - tri[t, 2]) * tri[t, 5]
    eps = standoff_of(tri, t, px, py, pz)
    if abs(plane) >= eps:
        return best_t, best_d, best_plane, best_eps
    _, qx, qy, qz = closest_point(tri, t, px, py, pz)
    d = np.sqrt((px - qx) ** 2 + (py - qy) ** 2 + (pz - qz) ** 2)
    if d < eps and (d < best_d or (d == best_d and t < best_t)):
        return t, d, plane, eps
    return best_t, best_d, best_plane, best_eps


@njit(cache=True, inline="always")
def _moved_off(tri, t, plane, eps, sx, sy, sz, px, py, pz):
    """p moved along t's normal to eps on its side of t's plane (s's side where p lies in it)."""
    if t < 0:
        return px, py, pz, False
    if plane == 0.0:
        start = (sx - tri[t, 0]) * tri[t, 3] + (sy - tri[t, 1]) * tri[t, 4] + (sz - tri[t, 2]) * tri[t, 5]
        side = 1.0 if start >= 0.0 else -1.0
    else:
        side = 1.0 if plane > 0.0 else -1.0
    shift = side * eps - plane
    return px + shift * tri[t, 3], py + shift * tri[t, 4], pz + shift * tri[t, 5], True


@njit(cache=True)
def keep_off(g, m, reach, sx, sy, sz, px, py, pz):
    """p kept off mesh m's triangles by their standoff (see the module's doc): (x, y, z, moved). Reads the grid's
    cells within `reach` (MeshArgs.standoff) of p; s (the path's start) picks the side where p lies in a plane."""
    tri, planes, _, cell_start, cell_tris, lo, cell, dims, cell_offset, margins, _, _, _ = g
    nx, ny = dims[m, 0], dims[m, 1]
    i0, i1, j0, j1, k0, k1 = cells_about(lo, cell, dims, m, px, py, pz, reach)
    far = reach + 2.0 * margins[m]  # the float32 planes rule out most entries (as in first_crossing)
    best_t, best_d, best_plane, best_eps = -1, np.inf, 0.0, 0.0
    for k in range(k0, k1 + 1):
        for j in range(j0, j1 + 1):
            for i in range(i0, i1 + 1):
                c = cell_offset[m] + i + nx * (j + ny * k)
                for e in range(cell_start[c], cell_start[c + 1]):
                    if abs(planes[e, 0] * px + planes[e, 1] * py + planes[e, 2] * pz - planes[e, 3]) >= far:
                        continue
                    best_t, best_d, best_plane, best_eps = _nearer(tri, cell_tris[e], px, py, pz, best_t, best_d,
                                                                   best_plane, best_eps)
    qx, qy, qz, moved = _moved_off(tri, best_t, best_plane, best_eps, sx, sy, sz, px, py, pz)
    if moved and first_crossing(g, m, px, py, pz, qx, qy, qz)[0] >= 0:  # in a crease the move would cross the
        return px, py, pz, False  # other face: it stays
    return qx, qy, qz, moved


@njit(cache=True, inline="always")
def keep_off_listed(tri, near, count, m, i, sx, sy, sz, px, py, pz):
    """keep_off from mass i's listed triangles, where p lies farther inside its listing ball than any standoff
    (so the triangles within reach are all listed)."""
    best_t, best_d, best_plane, best_eps = -1, np.inf, 0.0, 0.0
    for k in range(count):
        best_t, best_d, best_plane, best_eps = _nearer(tri, near[m, i, k], px, py, pz, best_t, best_d, best_plane,
                                                       best_eps)
    qx, qy, qz, moved = _moved_off(tri, best_t, best_plane, best_eps, sx, sy, sz, px, py, pz)
    if moved and listed_crossing(tri, near, count, m, i, px, py, pz, qx, qy, qz)[0] != -1:  # (the move stays in
        return px, py, pz, False  # the listing ball: its list answers, a tie as a crossing)
    return qx, qy, qz, moved
