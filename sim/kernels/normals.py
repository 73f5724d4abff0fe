"""Per-vertex normals, area weighted over the triangle mesh, unit length."""
import numpy as np
from numba import njit


@njit(cache=True)
def vertex_normals(x, triangles, out):
    """Sum each triangle's cross product (twice its area, along its normal) into its corners, then normalise."""
    out[:] = 0.0
    for t in range(triangles.shape[0]):
        a, b, c = triangles[t, 0], triangles[t, 1], triangles[t, 2]
        e1x, e1y, e1z = x[b, 0] - x[a, 0], x[b, 1] - x[a, 1], x[b, 2] - x[a, 2]
        e2x, e2y, e2z = x[c, 0] - x[a, 0], x[c, 1] - x[a, 1], x[c, 2] - x[a, 2]
        nx = e1y * e2z - e1z * e2y
        ny = e1z * e2x - e1x * e2z
        nz = e1x * e2y - e1y * e2x
        for v in (a, b, c):
            out[v, 0] += nx
            out[v, 1] += ny
            out[v, 2] += nz
    for i in range(out.shape[0]):
        norm = np.sqrt(out[i, 0] ** 2 + out[i, 1] ** 2 + out[i, 2] ** 2)
        if norm > 0.0:
            out[i, 0] /= norm
            out[i, 1] /= norm
            out[i, 2] /= norm
        else:  # a vertex whose triangles all collapsed: any unit vector keeps the contract
            out[i, 0], out[i, 1], out[i, 2] = 0.0, 1.0, 0.0
