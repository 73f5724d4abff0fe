"""The per-triangle tables of a mesh collider's build (sim.mesh_grid.build_mesh), as loops over the triangles.

Each function computes what the numpy expressions it replaced computed, operation for operation: sums of three
terms left to right (from +0.0 where numpy's sum starts there, which turns a sum of -0.0 terms into 0.0),
products and divisions in the same order, so a collider is the same bytes as before. The
numpy form made a temporary array per operation, and a 270k-triangle scan spent about a second of its build
in them. Two things stay in numpy, since numba would not give their bytes: arccos (numpy's vectorised one
differs from libm's in the last bit) and the mean edge that sizes the grid's cells (numpy sums pairwise).
"""
import numpy as np
from numba import njit


@njit(cache=True, inline="always")
def grouped_half_edges(corners, vertex_count, undirected):
    """Half-edge h = 3 t + k (triangle t's edge from corner k to corner k + 1) grouped with a counting sort
    by its first vertex, or by its lower one where `undirected`: (start (V + 1,), grouped (3T,), other (3T,)),
    group v holding grouped[start[v]:start[v + 1]], each with the edge's other vertex. A look-up then reads
    only a vertex's few edges."""
    h_count = corners.size
    start = np.zeros(vertex_count + 1, dtype=np.int64)
    for h in range(h_count):
        a, b = corners[h], corners[h + 1 if h % 3 != 2 else h - 2]
        start[(min(a, b) if undirected else a) + 1] += 1
    for v in range(vertex_count):
        start[v + 1] += start[v]
    fill = start[:-1].copy()
    grouped = np.empty(h_count, dtype=np.int64)
    other = np.empty(h_count, dtype=np.int64)
    for h in range(h_count):
        a, b = corners[h], corners[h + 1 if h % 3 != 2 else h - 2]
        key = min(a, b) if undirected else a
        grouped[fill[key]], other[fill[key]] = h, (max(a, b) if undirected else b)
        fill[key] += 1
    return start, grouped, other


@njit(cache=True)
def half_edge_twins(triangles, vertex_count):
    """For each half-edge h = 3 t + k (triangle t's edge from corner k to corner k + 1): the half-edge running
    the other way (itself for an edge from a vertex to itself), -1 where there is none, -2 where another
    half-edge runs the same way."""
    start, grouped, head = grouped_half_edges(triangles.reshape(-1), vertex_count, False)
    twin = np.full(grouped.size, -1, dtype=np.int64)
    for a in range(vertex_count):
        for e in range(start[a], start[a + 1]):
            h, b = grouped[e], head[e]
            duplicate = False
            for f in range(start[a], start[a + 1]):
                duplicate = duplicate or (f != e and head[f] == b)
            if duplicate:
                twin[h] = -2
                continue
            for f in range(start[b], start[b + 1]):
                if head[f] == a:
                    twin[h] = grouped[f]
                    break
    return twin


@njit(cache=True)
def reordered_twins(twins, order):
    """half_edge_twins of the triangles given[order], from those of a closed `given` (every twin found)."""
    rank = np.empty_like(order)
    for new in range(order.size):
        rank[order[new]] = new
    out = np.empty_like(twins)
    for new in range(order.size):
        for k in range(3):
            twin = twins[3 * order[new] + k]
            out[3 * new + k] = 3 * rank[twin // 3] + twin % 3
    return out


@njit(cache=True)
def morton_codes(centroid, lo, span):
    """(T,) uint64 z-order codes of points quantised to 1024 steps per axis of the box lo, lo + span."""
    out = np.zeros(centroid.shape[0], dtype=np.uint64)
    for t in range(centroid.shape[0]):
        code = 0
        for axis in range(3):
            q = int(min((centroid[t, axis] - lo[axis]) / span[axis] * 1024, 1023.0))
            for bit in range(10):
                code |= ((q >> bit) & 1) << (3 * bit + axis)
        out[t] = code
    return out


@njit(cache=True)
def triangle_rows(vertices, triangles, out):
    """MeshArgs.tri's rows into out (T, 16): first vertex a, unit normal (zero for a degenerate triangle),
    e1 = b - a, e2 = c - a, d00, d01, d11 and the barycentric denominator's inverse (0 where it vanishes)."""
    for t in range(triangles.shape[0]):
        a, b, c = triangles[t, 0], triangles[t, 1], triangles[t, 2]
        ax, ay, az = vertices[a, 0], vertices[a, 1], vertices[a, 2]
        e1x, e1y, e1z = vertices[b, 0] - ax, vertices[b, 1] - ay, vertices[b, 2] - az
        e2x, e2y, e2z = vertices[c, 0] - ax, vertices[c, 1] - ay, vertices[c, 2] - az
        nx, ny, nz = e1y * e2z - e1z * e2y, e1z * e2x - e1x * e2z, e1x * e2y - e1y * e2x  # np.cross
        length = np.sqrt(nx * nx + ny * ny + nz * nz)
        ok = length > 0.0
        if ok:
            nx, ny, nz = nx / length, ny / length, nz / length
        d00 = e1x * e1x + e1y * e1y + e1z * e1z
        d01 = 0.0 + e1x * e2x + e1y * e2y + e1z * e2z  # from +0.0, as numpy's sum: a sum of -0.0 terms is 0.0
        d11 = e2x * e2x + e2y * e2y + e2z * e2z
        den = d00 * d11 - d01 * d01
        inv = 1.0 / den if ok and den > 0.0 else 0.0
        row = (ax, ay, az, nx, ny, nz, e1x, e1y, e1z, e2x, e2y, e2z, d00, d01, d11, inv)
        for col in range(16):
            out[t, col] = row[col]


@njit(cache=True)
def corner_cosines(vertices, triangles):
    """(3, T) the cosine of each triangle's angle at corner k, between the edges to corners k + 1 and k + 2."""
    out = np.empty((3, triangles.shape[0]))
    for t in range(triangles.shape[0]):
        for k in range(3):
            p, q, r = triangles[t, k], triangles[t, (k + 1) % 3], triangles[t, (k + 2) % 3]
            ux, uy, uz = vertices[q, 0] - vertices[p, 0], vertices[q, 1] - vertices[p, 1], vertices[q, 2] - vertices[p, 2]
            vx, vy, vz = vertices[r, 0] - vertices[p, 0], vertices[r, 1] - vertices[p, 1], vertices[r, 2] - vertices[p, 2]
            lengths = np.sqrt(ux * ux + uy * uy + uz * uz) * np.sqrt(vx * vx + vy * vy + vz * vz)
            out[k, t] = (0.0 + ux * vx + uy * vy + uz * vz) / (1e-300 if lengths < 1e-300 else lengths)  # NaN stays
    return out


@njit(cache=True)
def pseudo_normal_sums(triangles, normals, angles, twins, vertex_count):
    """Angle-weighted vertex normals (V, 3) and each triangle's three edge normals (T, 9), the sums of the two
    faces at each edge, from corner_cosines' angles and half_edge_twins of a closed mesh. Each vertex sums its
    terms in np.bincount's order, from 0.0, as it does; an edge's two terms commute."""
    t_count = triangles.shape[0]
    vertex = np.zeros((vertex_count, 3))
    for k in range(3):
        for t in range(t_count):
            v = triangles[t, k]
            for c in range(3):
                vertex[v, c] += normals[t, c] * angles[k, t]
    edge = np.empty((t_count, 9))
    for t in range(t_count):
        for k in range(3):
            h = 3 * t + k
            g = twins[h] // 3  # (an edge from a vertex to itself is its own twin: a degenerate face, normal 0)
            for c in range(3):
                edge[t, 3 * k + c] = (0.0 + normals[t, c]) + normals[g, c]
    return vertex, edge


@njit(cache=True)
def triangle_spheres(vertices, triangles):
    """(T, 4) each triangle's centroid and the largest distance from it to a corner."""
    out = np.empty((triangles.shape[0], 4))
    for t in range(triangles.shape[0]):
        a, b, c = triangles[t, 0], triangles[t, 1], triangles[t, 2]
        cx = (vertices[a, 0] + vertices[b, 0] + vertices[c, 0]) / 3.0
        cy = (vertices[a, 1] + vertices[b, 1] + vertices[c, 1]) / 3.0
        cz = (vertices[a, 2] + vertices[b, 2] + vertices[c, 2]) / 3.0
        far = 0.0
        for v in (a, b, c):
            dx, dy, dz = vertices[v, 0] - cx, vertices[v, 1] - cy, vertices[v, 2] - cz
            far = max(far, np.sqrt(dx * dx + dy * dy + dz * dz))
        out[t, 0], out[t, 1], out[t, 2], out[t, 3] = cx, cy, cz, far
    return out


@njit(cache=True)
def edge_lengths(vertices, triangles):
    """(T, 3) the lengths of a - c, b - a and c - b (np.roll's order)."""
    out = np.empty((triangles.shape[0], 3))
    for t in range(triangles.shape[0]):
        for k in range(3):
            p, q = triangles[t, k], triangles[t, (k + 2) % 3]
            dx, dy, dz = vertices[p, 0] - vertices[q, 0], vertices[p, 1] - vertices[q, 1], vertices[p, 2] - vertices[q, 2]
            out[t, k] = np.sqrt(dx * dx + dy * dy + dz * dz)
    return out


@njit(cache=True)
def winding_numbers(vertices, triangles, points):
    """(P,) generalised winding numbers of points (van Oosterom and Strackee's solid angles / 4 pi), about 1
    inside a closed mesh and 0 outside: only which side of 1/2 each falls matters, so libm's atan2 serves."""
    out = np.zeros(points.shape[0])
    for p in range(points.shape[0]):
        px, py, pz = points[p, 0], points[p, 1], points[p, 2]
        total = 0.0
        for t in range(triangles.shape[0]):
            a, b, c = triangles[t, 0], triangles[t, 1], triangles[t, 2]
            ax, ay, az = vertices[a, 0] - px, vertices[a, 1] - py, vertices[a, 2] - pz
            bx, by, bz = vertices[b, 0] - px, vertices[b, 1] - py, vertices[b, 2] - pz
            cx, cy, cz = vertices[c, 0] - px, vertices[c, 1] - py, vertices[c, 2] - pz
            la = np.sqrt(ax * ax + ay * ay + az * az)
            lb = np.sqrt(bx * bx + by * by + bz * bz)
            lc = np.sqrt(cx * cx + cy * cy + cz * cz)
            det = ax * (by * cz - bz * cy) + ay * (bz * cx - bx * cz) + az * (bx * cy - by * cx)
            den = (la * lb * lc + (ax * bx + ay * by + az * bz) * lc + (bx * cx + by * cy + bz * cz) * la +
                   (cx * ax + cy * ay + cz * az) * lb)
            total += np.arctan2(det, den)
        out[p] = total / (2.0 * np.pi)
    return out


@njit(cache=True)
def triangle_boxes(vertices, triangles):
    """(T, 3) and (T, 3): each triangle's box, its corners' least and greatest coordinates."""
    lo, hi = np.empty((triangles.shape[0], 3)), np.empty((triangles.shape[0], 3))
    for t in range(triangles.shape[0]):
        for d in range(3):
            a, b, c = vertices[triangles[t, 0], d], vertices[triangles[t, 1], d], vertices[triangles[t, 2], d]
            lo[t, d], hi[t, d] = min(a, b, c), max(a, b, c)
    return lo, hi


@njit(cache=True)
def triple_products(vertices, triangles):
    """(T,) a . (b x c) of each triangle's corners: their sum is six times a closed mesh's signed volume."""
    out = np.empty(triangles.shape[0])
    for t in range(triangles.shape[0]):
        a, b, c = vertices[triangles[t, 0]], vertices[triangles[t, 1]], vertices[triangles[t, 2]]
        out[t] = (0.0 + a[0] * (b[1] * c[2] - b[2] * c[1]) + a[1] * (b[2] * c[0] - b[0] * c[2])
                  + a[2] * (b[0] * c[1] - b[1] * c[0]))
    return out


@njit(cache=True)
def plane_rows(tri):
    """(T, 4) float32 each triangle's unit normal and offset n . a (from MeshArgs.tri's rows)."""
    out = np.empty((tri.shape[0], 4), dtype=np.float32)
    for t in range(tri.shape[0]):
        offset = 0.0 + tri[t, 3] * tri[t, 0] + tri[t, 4] * tri[t, 1] + tri[t, 5] * tri[t, 2]
        out[t, 0], out[t, 1], out[t, 2], out[t, 3] = tri[t, 3], tri[t, 4], tri[t, 5], offset
    return out


@njit(cache=True)
def winding_flips(triangles, vertex_count):
    """(T,) bool: the faces to turn so that a watertight mesh runs each edge once each way, or an empty array
    where it is not watertight (an edge with other than two faces, or a face with a repeated corner) or cannot
    be wound alike (a one-sided surface). The faces are walked across their edges from each piece's first
    face; a piece then keeps the winding most of its faces have in the file."""
    t_count = triangles.shape[0]
    corners = triangles.reshape(-1)
    none = np.zeros(0, dtype=np.bool_)
    for h in range(corners.size):
        if corners[h] == corners[h + 1 if h % 3 != 2 else h - 2]:
            return none
    start, grouped, upper = grouped_half_edges(corners, vertex_count, True)
    partner = np.empty(corners.size, dtype=np.int64)  # the other face's half-edge along the same edge
    for v in range(vertex_count):
        for e in range(start[v], start[v + 1]):
            found = 0
            for f in range(start[v], start[v + 1]):
                if f != e and upper[f] == upper[e]:
                    found += 1
                    partner[grouped[e]] = grouped[f]
            if found != 1:
                return none
    flip = np.zeros(t_count, dtype=np.bool_)
    seen = np.zeros(t_count, dtype=np.bool_)
    queue = np.empty(t_count, dtype=np.int64)
    for seed in range(t_count):
        if seen[seed]:
            continue
        seen[seed] = True
        queue[0], head, tail, turned = seed, 0, 1, 0
        while head < tail:
            face = queue[head]
            head += 1
            for k in range(3):
                h = 3 * face + k
                g = partner[h]
                other = g // 3
                # the two half-edges start at the same vertex: the faces run the edge the same way
                wanted = flip[face] != (corners[g] == corners[h])
                if not seen[other]:
                    seen[other], flip[other] = True, wanted
                    turned += wanted
                    queue[tail] = other
                    tail += 1
                elif flip[other] != wanted:
                    return none
        if 2 * turned > tail:  # most of this piece's faces were turned: turn the piece back instead
            for q in range(tail):
                flip[queue[q]] = not flip[queue[q]]
    return flip
