"""Moving pins and moving colliders, each substep at the substep's time (sim.kernels.paths evaluates the poses).

A substep runs from t0 = clock dt to t1 = t0 + dt. A moving pin's mass is set to its path's place at t1 and
its last position to the place at t0, so Verlet sees the pin's velocity. A moving collider's current
placement (Colliders.planes / .spheres) is its rest placement under the pose at t1, and collide_moving applies
the reference's rules to it with two changes that make them relative to the moving surface:
  - a plane's crossing is judged by the mass's side of the plane then (last position, pose at t0) and now
    (new position, pose at t1), so a plane that rises under a resting mass lifts it instead of passing it;
  - friction keeps (1 - friction) of the motion relative to the surface: the mass goes to
    c + (1 - friction) (target - c), where c is the surface's own point at the mass's last position carried
    by the surface from t0 to t1 (c = x_last for a still collider: the reference's rule). A collider that
    moves carries what rests on it; friction 1 moves it exactly with the surface.
A moving mesh is never rebuilt: the masses' new positions go into its rest frame by the pose at t1, their last
positions by the pose at t0, sim.kernels.mesh_collisions runs there on the mesh's own grid, and the masses it
moved come back by the pose at t1. In the mesh's frame the motion is relative, so its friction is too.
"""
from typing import NamedTuple

import numpy as np
from numba import njit

from sim.kernels.mesh_collisions import collide_meshes
from sim.kernels.mesh_hold import hold_meshes
from sim.kernels.paths import IDENTITY_POSE, POSE_SIZE, PathTable, apply_pose, carry, path_pose, rotate, to_rest
from sim.kernels.surface import SURFACE_OFFSET
from sim.mesh_grid import mesh_args


class MotionArgs(NamedTuple):
    """What moves, built once by sim.corrections.Corrections; `on` False skips it all."""
    on: bool
    colliders_move: bool  # some plane or sphere has a path
    clock: np.ndarray  # (1,) int64: substeps done (the wind reads it too)
    dt: float
    paths: PathTable
    path_poses: np.ndarray  # (Q, 2, 12) scratch: every path's pose at t0 and t1
    pin_index: np.ndarray  # (M,) int64: moving pinned masses
    pin_path: np.ndarray  # (M,) int64: the path each follows
    pin_rest: np.ndarray  # (M, 3): its place at rest
    plane_path: np.ndarray  # (P,) int64: path of each plane, -1 if it stays
    plane_rest: np.ndarray  # (P, 7): the scene's planes
    planes_before: np.ndarray  # (P, 7) scratch: the planes at t0
    sphere_path: np.ndarray  # (K,) int64
    sphere_rest: np.ndarray  # (K, 5)
    collider_poses: np.ndarray  # (P + K, 2, 12) scratch: each plane's, then sphere's pose at t0 and t1
    meshes_move: bool  # some mesh has a path: meshes go through `meshes`, one at a time, not Colliders.meshes
    mesh_path: np.ndarray  # (Mm,) int64
    meshes: tuple  # MeshArgs of each mesh alone, where meshes move (else one empty placeholder)
    local: np.ndarray  # (3, N, 3) scratch: positions, last positions, positions before the pass, in a mesh's frame


IDENTITY_POSE_ARRAY = IDENTITY_POSE  # a global array: a constant in the kernels


@njit(cache=True, error_model="numpy")
def move(x, x_last, motion, planes, spheres):
    """Poses at t0 and t1; the moving pins to their places; `planes` and `spheres` (the Colliders' current
    placement) to their poses at t1."""
    t0 = motion.clock[0] * motion.dt
    t1 = (motion.clock[0] + 1) * motion.dt
    poses = motion.path_poses
    for q in range(poses.shape[0]):
        path_pose(motion.paths, q, t0, poses[q, 0])
        path_pose(motion.paths, q, t1, poses[q, 1])
    for m in range(motion.pin_index.shape[0]):
        k, q = motion.pin_index[m], motion.pin_path[m]
        rx, ry, rz = motion.pin_rest[m, 0], motion.pin_rest[m, 1], motion.pin_rest[m, 2]
        x[k, 0], x[k, 1], x[k, 2] = apply_pose(poses[q, 1], rx, ry, rz)
        x_last[k, 0], x_last[k, 1], x_last[k, 2] = apply_pose(poses[q, 0], rx, ry, rz)
    if not motion.colliders_move:
        return
    n_planes = planes.shape[0]
    for p in range(n_planes):
        q = motion.plane_path[p]
        for when in range(2):
            pose = motion.collider_poses[p, when]
            for e in range(POSE_SIZE):
                pose[e] = IDENTITY_POSE_ARRAY[e] if q < 0 else poses[q, when, e]
        rest = motion.plane_rest[p]
        for when, out in ((0, motion.planes_before[p]), (1, planes[p])):
            pose = motion.collider_poses[p, when]
            out[0], out[1], out[2] = apply_pose(pose, rest[0], rest[1], rest[2])
            out[3], out[4], out[5] = rotate(pose, rest[3], rest[4], rest[5])
            out[6] = rest[6]
    for s in range(spheres.shape[0]):
        q = motion.sphere_path[s]
        for when in range(2):
            pose = motion.collider_poses[n_planes + s, when]
            for e in range(POSE_SIZE):
                pose[e] = IDENTITY_POSE_ARRAY[e] if q < 0 else poses[q, when, e]
        rest = motion.sphere_rest[s]
        spheres[s, 0], spheres[s, 1], spheres[s, 2] = apply_pose(motion.collider_poses[n_planes + s, 1],
                                                                 rest[0], rest[1], rest[2])


@njit(cache=True, error_model="numpy")
def _collide_moving_mesh(x, x_last, pinned, args, now, before, local, contacts):
    """One moving mesh's pass in its own frame (see the module's doc)."""
    lx, ll, l0 = local[0], local[1], local[2]
    for i in range(x.shape[0]):
        lx[i, 0], lx[i, 1], lx[i, 2] = to_rest(now, x[i, 0], x[i, 1], x[i, 2])
        ll[i, 0], ll[i, 1], ll[i, 2] = to_rest(before, x_last[i, 0], x_last[i, 1], x_last[i, 2])
        l0[i, 0], l0[i, 1], l0[i, 2] = lx[i, 0], lx[i, 1], lx[i, 2]
    collide_meshes(lx, ll, pinned, args, contacts)
    for i in range(x.shape[0]):
        if lx[i, 0] != l0[i, 0] or lx[i, 1] != l0[i, 1] or lx[i, 2] != l0[i, 2]:
            x[i, 0], x[i, 1], x[i, 2] = apply_pose(now, lx[i, 0], lx[i, 1], lx[i, 2])


@njit(cache=True, error_model="numpy")
def collide_moving(x, x_last, pinned, planes, spheres, meshes, motion, contacts):
    """collide_objects's rules on moving colliders, then the meshes (`meshes`, the Colliders' MeshArgs, where
    none moves; see the module's doc). Returns the number of masses moved."""
    before_planes = motion.planes_before
    poses = motion.collider_poses
    n_planes = planes.shape[0]
    touched = 0
    for i in range(x.shape[0]):
        contacts[i] = 0
        if pinned[i]:
            continue
        for p in range(n_planes):
            d_now = ((x[i, 0] - planes[p, 0]) * planes[p, 3] + (x[i, 1] - planes[p, 1]) * planes[p, 4]
                     + (x[i, 2] - planes[p, 2]) * planes[p, 5])
            b = before_planes[p]
            d_last = (x_last[i, 0] - b[0]) * b[3] + (x_last[i, 1] - b[1]) * b[4] + (x_last[i, 2] - b[2]) * b[5]
            if (d_now >= 0.0) == (d_last >= 0.0):
                continue
            side = 1.0 if d_last >= 0.0 else -1.0
            keep = 1.0 - planes[p, 6]
            cx, cy, cz = carry(poses[p, 1], poses[p, 0], x_last[i, 0], x_last[i, 1], x_last[i, 2])
            for c, base in ((0, cx), (1, cy), (2, cz)):
                nc = planes[p, 3 + c]
                target = x[i, c] - d_now * nc + side * SURFACE_OFFSET * nc
                x[i, c] = base + keep * (target - base)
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
            if dist == 0.0:
                dx, dy, dz, dist = 0.0, 1.0, 0.0, 1.0
            keep = 1.0 - spheres[s, 4]
            pose = poses[n_planes + s]
            cx, cy, cz = carry(pose[1], pose[0], x_last[i, 0], x_last[i, 1], x_last[i, 2])
            x[i, 0] = cx + keep * (spheres[s, 0] + dx / dist * r - cx)
            x[i, 1] = cy + keep * (spheres[s, 1] + dy / dist * r - cy)
            x[i, 2] = cz + keep * (spheres[s, 2] + dz / dist * r - cz)
            contacts[i] = 1
    if motion.meshes_move:
        for m in range(motion.mesh_path.shape[0]):
            q = motion.mesh_path[m]
            if q < 0:
                collide_meshes(x, x_last, pinned, motion.meshes[m], contacts)
            else:
                _collide_moving_mesh(x, x_last, pinned, motion.meshes[m], motion.path_poses[q, 1],
                                     motion.path_poses[q, 0], motion.local, contacts)
    elif meshes.count > 0:
        collide_meshes(x, x_last, pinned, meshes, contacts)
    for i in range(x.shape[0]):
        touched += contacts[i]
    return touched


@njit(cache=True, error_model="numpy")
def hold_moving(x, pinned, motion):
    """sim.kernels.mesh_hold after the stretch limit, where meshes move: each mesh in its own frame at t1, where
    its pass left `after`."""
    lx, l0 = motion.local[0], motion.local[2]
    for m in range(motion.mesh_path.shape[0]):
        q = motion.mesh_path[m]
        if q < 0:
            hold_meshes(x, pinned, motion.meshes[m])
            continue
        now = motion.path_poses[q, 1]
        for i in range(x.shape[0]):
            lx[i, 0], lx[i, 1], lx[i, 2] = to_rest(now, x[i, 0], x[i, 1], x[i, 2])
            l0[i, 0], l0[i, 1], l0[i, 2] = lx[i, 0], lx[i, 1], lx[i, 2]
        hold_meshes(lx, pinned, motion.meshes[m])
        for i in range(x.shape[0]):
            if lx[i, 0] != l0[i, 0] or lx[i, 1] != l0[i, 1] or lx[i, 2] != l0[i, 2]:
                x[i, 0], x[i, 1], x[i, 2] = apply_pose(now, lx[i, 0], lx[i, 1], lx[i, 2])


def motion_args(model, clock) -> MotionArgs:
    """MotionArgs of a model (placeholders of the same types where nothing moves: one compilation)."""
    paths = model.paths
    moving_pins = np.flatnonzero(model.pin_paths >= 0)
    colliders_move = model.colliders_move
    meshes_move = bool((model.mesh_paths >= 0).any())
    n = model.num_masses
    return MotionArgs(
        on=bool(paths.count > 0), colliders_move=colliders_move, clock=clock, dt=float(model.dt), paths=paths,
        path_poses=np.zeros((paths.count, 2, POSE_SIZE)),
        pin_index=moving_pins.astype(np.int64), pin_path=model.pin_paths[moving_pins].astype(np.int64),
        pin_rest=np.ascontiguousarray(model.rest_positions[moving_pins]),
        plane_path=model.plane_paths.astype(np.int64), plane_rest=model.planes.copy(),
        planes_before=model.planes.copy(),
        sphere_path=model.sphere_paths.astype(np.int64), sphere_rest=model.spheres.copy(),
        collider_poses=np.zeros((model.planes.shape[0] + model.spheres.shape[0], 2, POSE_SIZE)),
        meshes_move=meshes_move, mesh_path=model.mesh_paths.astype(np.int64),
        meshes=tuple(mesh_args([mesh], n) for mesh in model.meshes) if meshes_move else (mesh_args((), 1),),
        local=np.zeros((3, n if meshes_move else 1, 3)))
