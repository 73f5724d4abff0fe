"""The cloth grid of the reference: mass positions, springs in creation order, and the render mesh."""
from __future__ import annotations

import numpy as np

STRUCTURAL, SHEARING, BENDING = 0, 1, 2
KIND_NAMES = ("structural", "shearing", "bending")
BENDING_SCALE = 0.2  # the reference's bending springs are five times softer than ks


def grid_positions(width, height, nw, nh, orientation, seed) -> np.ndarray:
    """Row-major (index = y*nw + x) initial positions, as the reference builds them."""
    i = np.arange(nw, dtype=np.float64)
    j = np.arange(nh, dtype=np.float64)
    u = width * i / (nw - 1.0)
    v = height * j / (nh - 1.0)
    uu, vv = np.meshgrid(u, v)  # shape (nh, nw): row y, column x
    pos = np.empty((nh, nw, 3), dtype=np.float64)
    if orientation == 0:  # horizontal: y = 1, spread over x and z
        pos[..., 0], pos[..., 1], pos[..., 2] = uu, 1.0, vv
    else:  # vertical: spread over x and y, tiny random z so the cloth can buckle
        rng = np.random.default_rng(seed)
        pos[..., 0], pos[..., 1] = uu, vv
        pos[..., 2] = rng.uniform(-1.0, 1.0, size=(nh, nw)) / 1000.0
    return pos.reshape(-1, 3)


def grid_springs(nw, nh) -> tuple[np.ndarray, np.ndarray]:
    """(pairs (S, 2), kinds (S,)) created per mass in row-major order, each mass linking back to:
    structural left, structural above, shearing upper-left, shearing upper-right, bending two left, two above."""
    y, x = np.divmod(np.arange(nw * nh), nw)
    idx = y * nw + x
    offsets = [  # (dx, dy, kind): the partner is at (x + dx, y + dy)
        (-1, 0, STRUCTURAL), (0, -1, STRUCTURAL),
        (-1, -1, SHEARING), (1, -1, SHEARING),
        (-2, 0, BENDING), (0, -2, BENDING),
    ]
    partner = np.full((idx.size, len(offsets)), -1, dtype=np.int64)
    for k, (dx, dy, _) in enumerate(offsets):
        px, py = x + dx, y + dy
        ok = (px >= 0) & (px < nw) & (py >= 0)
        partner[ok, k] = py[ok] * nw + px[ok]
    kinds = np.broadcast_to(np.array([o[2] for o in offsets], dtype=np.int8), partner.shape)
    owner = np.broadcast_to(idx[:, None], partner.shape)
    keep = partner >= 0  # row-major flattening keeps per-mass creation order
    pairs = np.stack([owner[keep], partner[keep]], axis=1)
    return np.ascontiguousarray(pairs), np.ascontiguousarray(kinds[keep])


def grid_triangles(nw, nh) -> np.ndarray:
    """Two triangles per quad, wound so a horizontal cloth's normals point up (+y)."""
    y, x = np.divmod(np.arange((nw - 1) * (nh - 1)), nw - 1)
    a = y * nw + x
    b, c = a + 1, a + nw
    d = c + 1
    tris = np.stack([np.stack([a, c, b], 1), np.stack([b, c, d], 1)], axis=1)
    return tris.reshape(-1, 3).astype(np.uint32)


def grid_uvs(nw, nh) -> np.ndarray:
    y, x = np.divmod(np.arange(nw * nh), nw)
    return np.stack([x / (nw - 1.0), y / (nh - 1.0)], axis=1).astype(np.float32)
