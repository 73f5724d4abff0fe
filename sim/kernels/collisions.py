"""Sphere and plane collisions of the reference, per mass and independent, then the meshes
(sim.kernels.mesh_collisions). The planes and spheres run on one thread: a few flops per mass, cheaper than a
parallel launch at the reference sizes. The meshes, a few hundred nanoseconds per mass near them, take the
substep loop's threads. Both are callable from a fused substep loop."""
from typing import NamedTuple

import numpy as np
from numba import njit

from sim.kernels.mesh_collisions import MeshArgs, collide_meshes_shared
from sim.kernels.surface import SURFACE_OFFSET



class Colliders(NamedTuple):
    """The scene's objects, built once by sim.corrections.Corrections."""
    has_objects: bool  # False: the pass is skipped
    planes: np.ndarray  # (P, 7): point xyz, unit normal xyz, friction
    spheres: np.ndarray  # (K, 5): origin xyz, radius, friction
    contacts: np.ndarray  # (N,) uint8 scratch: 1 where the last pass moved a mass
    meshes: MeshArgs  # triangle meshes, after the planes and spheres (count 0: none)


@njit(cache=True, fastmath=False)
def collide_objects(x, x_last, pinned, planes, spheres, contacts):
    """Planes first, then spheres (the reference's order). contacts[i] = 1 if mass i was moved."""
    n = x.shape[0]
    for i in range(n):
        contacts[i] = 0
        if pinned[i]:
            continue
        for p in range(planes.shape[0]):
            px, py, pz = planes[p, 0], planes[p, 1], planes[p, 2]
            nx, ny, nz = planes[p, 3], planes[p, 4], planes[p, 5]
            d_now = (x[i, 0] - px) * nx + (x[i, 1] - py) * ny + (x[i, 2] - pz) * nz
            d_last = (x_last[i, 0] - px) * nx + (x_last[i, 1] - py) * ny + (x_last[i, 2] - pz) * nz
            # a mass exactly on the plane counts as on the positive side
            if (d_now >= 0.0) == (d_last >= 0.0):
                continue
            side = 1.0 if d_last >= 0.0 else -1.0
            keep = 1.0 - planes[p, 6]
            for c in range(3):
                nc = planes[p, 3 + c]
                target = x[i, c] - d_now * nc + side * SURFACE_OFFSET * nc
                x[i, c] = x_last[i, c] + keep * (target - x_last[i, c])
            contacts[i] = 1
        for s in range(spheres.shape[0]):
            dx = x[i, 0] - spheres[s, 0]
            dy = x[i, 1] - spheres[s, 1]
            dz = x[i, 2] - spheres[s, 2]
            r = spheres[s, 3]
            dist2 = dx * dx + dy * dy + dz * dz
            if dist2 > r * r:
                continue
            dist = np.sqrt(dist2)
            if dist == 0.0:  # at the centre any direction is as good; the reference divides by zero
                dx, dy, dz, dist = 0.0, 1.0, 0.0, 1.0
            keep = 1.0 - spheres[s, 4]
            tx = spheres[s, 0] + dx / dist * r
            ty = spheres[s, 1] + dy / dist * r
            tz = spheres[s, 2] + dz / dist * r
            x[i, 0] = x_last[i, 0] + keep * (tx - x_last[i, 0])
            x[i, 1] = x_last[i, 1] + keep * (ty - x_last[i, 1])
            x[i, 2] = x_last[i, 2] + keep * (tz - x_last[i, 2])
            contacts[i] = 1


@njit(cache=True, error_model="numpy", inline="always")
def collide(x, x_last, pinned, colliders, chunks):
    """collide_objects over Colliders, the meshes in `chunks` shares. Returns the number of masses moved."""
    contacts = colliders.contacts
    collide_objects(x, x_last, pinned, colliders.planes, colliders.spheres, contacts)
    if colliders.meshes.count > 0:
        collide_meshes_shared(x, x_last, pinned, colliders.meshes, contacts, chunks)
    touched = 0
    for i in range(contacts.shape[0]):
        touched += contacts[i]
    return touched
