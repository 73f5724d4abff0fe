"""The static Model: everything about a scene that does not change while it runs."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sim import grid
from sim.kernels.paths import PathTable, is_still, path_table, poses_at
from sim.mesh_grid import MeshCollider, build_mesh
from sim.kernels.springs import DIRECTIONS
from sim.modes import SelfCollision

REFERENCE_SUBSTEPS = 30  # the step a scene's damping percent refers to when simulation_steps is "auto"


@dataclass(frozen=True, eq=False)
class Model:
    num_width_points: int
    num_height_points: int
    width: float
    height: float
    rest_positions: np.ndarray  # (N, 3) float64, the grid as built: frame 0
    mass: float  # every point mass weighs the same
    pinned: np.ndarray  # (N,) bool
    gravity: np.ndarray  # (3,) m/s^2
    damping: float  # fraction of velocity lost per substep (scene percent / 100 at the scene's own step)
    frames_per_sec: float
    substeps: int
    # Springs in creation order. All of them take part in the stretch limit; only enabled kinds exert force.
    springs: np.ndarray  # (S, 2) int64: (owner, partner)
    spring_kinds: np.ndarray  # (S,) int8: grid.STRUCTURAL / SHEARING / BENDING
    rest_lengths: np.ndarray  # (S,) float64
    spring_ks: np.ndarray  # (S,) float64: ks, 0.2 ks for bending, 0 for a disabled kind
    enabled_kinds: tuple  # names of the kinds that exert force
    # The same springs as stencils over the grid, one per direction of sim.kernels.springs.DIRECTIONS:
    direction_rest: np.ndarray  # (6, nh, nw) rest length of the spring a mass owns that way; 0 if none
    direction_ks: np.ndarray  # (6,) stiffness of that direction's kind
    direction_active: np.ndarray  # (6,) bool: the kind is enabled, so the direction exerts force
    # Colliders, in the order they act: planes first, then spheres (the reference reads scene keys sorted).
    spheres: np.ndarray  # (K, 5): origin xyz, radius, friction
    planes: np.ndarray  # (P, 7): point xyz, unit normal xyz, friction
    meshes: tuple  # MeshCollider per scene `mesh` entry, after the spheres, in the scene's order
    thickness: float
    self_collision: SelfCollision
    hash_box: np.ndarray  # (3,) box size of the self-collision hash
    triangles: np.ndarray  # (M, 3) uint32, for normals and rendering
    uvs: np.ndarray  # (N, 2) float32
    # What moves (sim.kernels.paths, sim.kernels.motion): every path that is not still, and who follows which.
    paths: PathTable
    sphere_paths: np.ndarray  # (K,) int64: the path of each sphere, -1 if it stays
    plane_paths: np.ndarray  # (P,) int64
    mesh_paths: np.ndarray  # (Mm,) int64
    pin_paths: np.ndarray  # (N,) int64: the path of each pinned mass that moves, else -1
    wind: dict | None  # the scene's simulation.wind, None when there is none or its drag is 0 (sim.kernels.wind)

    @property
    def num_masses(self) -> int:
        return self.rest_positions.shape[0]

    @property
    def dt(self) -> float:
        # The reference's 1/frames_per_sec/simulation_steps, in the same order of operations.
        return 1.0 / self.frames_per_sec / self.substeps

    @property
    def pinned_indices(self) -> np.ndarray:
        return np.flatnonzero(self.pinned).astype(np.uint32)

    @property
    def colliders_move(self) -> bool:
        return bool((self.sphere_paths >= 0).any() or (self.plane_paths >= 0).any() or (self.mesh_paths >= 0).any())

    def initial_positions(self) -> np.ndarray:
        """Frame 0: the grid as built, with the moving pins where their paths start."""
        positions = self.rest_positions.copy()
        moving = np.flatnonzero(self.pin_paths >= 0)
        if moving.size:
            poses = poses_at(self.paths, 0.0)[self.pin_paths[moving]]
            rest = self.rest_positions[moving]
            positions[moving] = np.einsum("mij,mj->mi", poses[:, :9].reshape(-1, 3, 3), rest) + poses[:, 9:]
        return positions

    def active_springs(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(springs, rest_lengths, ks) of the springs that exert force (a disabled kind's have ks 0), in creation
        order, contiguous for the kernels."""
        active = self.spring_ks > 0
        return (np.ascontiguousarray(self.springs[active]), np.ascontiguousarray(self.rest_lengths[active]),
                np.ascontiguousarray(self.spring_ks[active]))


def _direction_rest(pairs, kinds, rest, nw, nh):
    """Scatter the spring list's rest lengths into per-direction grids (owner-indexed)."""
    out = np.zeros((len(DIRECTIONS), nh, nw))
    oy, ox = np.divmod(pairs[:, 0], nw)
    py, px = np.divmod(pairs[:, 1], nw)
    for d, (dx, dy) in enumerate(DIRECTIONS):
        sel = (px - ox == dx) & (py - oy == dy)
        out[d, oy[sel], ox[sel]] = rest[sel]
    return out


def substep_damping(percent: float, scene_substeps: int, substeps: int) -> float:
    """The scene's damping percent is per substep at its own step; as a rate c = percent/100 * fps *
    scene_substeps it gives c * dt per substep at any other step, so every step targets the same continuous
    model. At the scene's own step it is exactly percent / 100 (verlet stays bit-for-bit the reference)."""
    fraction = percent / 100.0
    if substeps == scene_substeps:
        return fraction
    return min(fraction * scene_substeps / substeps, 1.0)


def _motion(scene: dict, positions: np.ndarray, pinned: np.ndarray, nw: int):
    """(paths, sphere_paths, plane_paths, mesh_paths, pin_paths): the scene's moving objects and pins, still
    paths left out (so a scene of still paths is bit for bit the scene without them)."""
    paths = []

    def add(motion, pivot):
        if motion is None or is_still(motion):
            return -1
        paths.append({**motion, "pivot": motion.get("pivot", pivot)})
        return len(paths) - 1

    sphere_paths = [add(s.get("motion"), s["origin"]) for s in scene.get("sphere", [])]
    plane_paths = [add(p.get("motion"), p["point"]) for p in scene.get("plane", [])]
    mesh_paths = [add(m.get("motion"), m.get("origin", [0.0, 0.0, 0.0])) for m in scene.get("mesh") or []]
    pin_paths = np.full(positions.shape[0], -1, dtype=np.int64)
    for group in scene["cloth"].get("pin_motion", []):
        pins = group.get("pins")
        members = np.flatnonzero(pinned) if pins is None else np.array([y * nw + x for x, y in pins], np.int64)
        q = add(group, positions[members].mean(axis=0).tolist() if members.size else [0.0, 0.0, 0.0])
        if q >= 0:
            pin_paths[members] = q
    return (path_table(paths), np.array(sphere_paths, np.int64), np.array(plane_paths, np.int64),
            np.array(mesh_paths, np.int64), pin_paths)


def prepare_meshes(scene: dict, meshes) -> tuple:
    """MeshColliders for the scene's `mesh` entries from their world-space (vertices, triangles), in order;
    MeshColliders already built pass through (a caller building many models builds the grids once)."""
    entries = scene.get("mesh") or []
    meshes = list(meshes or ())
    if len(meshes) != len(entries):
        raise ValueError(f"the scene has {len(entries)} meshes and {len(meshes)} were given "
                         f"(read them with schemas.meshes.scene_meshes)")
    return tuple(m if isinstance(m, MeshCollider) else build_mesh(m[0], m[1], float(e["friction"]))
                 for m, e in zip(meshes, entries))


def build_model(scene: dict, substeps: int | None = None, meshes=()) -> Model:
    """Build the static model of a validated, normalised scene dict (see schemas.scene). `substeps` overrides
    the scene's simulation_steps (and must be given when that is "auto": see sim.stability). `meshes`: the
    scene's mesh colliders as arrays or MeshColliders (prepare_meshes); sim reads no files."""
    cloth, settings = scene["cloth"], scene["simulation"]
    scene_substeps = settings["simulation_steps"]
    if scene_substeps == "auto":
        if substeps is None:
            raise ValueError('simulation.simulation_steps is "auto": choose the substeps first (sim.stability)')
        scene_substeps = REFERENCE_SUBSTEPS
    scene_substeps = int(scene_substeps)
    substeps = scene_substeps if substeps is None else int(substeps)
    nw, nh = int(cloth["num_width_points"]), int(cloth["num_height_points"])
    width, height = float(cloth["width"]), float(cloth["height"])
    positions = grid.grid_positions(width, height, nw, nh, cloth["orientation"], settings["seed"])
    n = nw * nh

    pinned = np.zeros(n, dtype=bool)
    for x, y in cloth.get("pinned", []):
        pinned[y * nw + x] = True

    pairs, kinds = grid.grid_springs(nw, nh)
    rest = np.linalg.norm(positions[pairs[:, 0]] - positions[pairs[:, 1]], axis=1)
    enabled = {grid.STRUCTURAL: cloth["enable_structural"], grid.SHEARING: cloth["enable_shearing"],
               grid.BENDING: cloth["enable_bending"]}
    ks = float(cloth["ks"])
    kind_ks = np.array([ks if enabled[k] else 0.0 for k in (grid.STRUCTURAL, grid.SHEARING, grid.BENDING)])
    kind_ks[grid.BENDING] *= grid.BENDING_SCALE
    spring_ks = kind_ks[kinds]
    direction_kinds = np.array([grid.STRUCTURAL, grid.STRUCTURAL, grid.SHEARING, grid.SHEARING,
                                grid.BENDING, grid.BENDING])

    spheres = np.array([[*s["origin"], s["radius"], s["friction"]] for s in scene.get("sphere", [])],
                       dtype=np.float64).reshape(-1, 5)
    planes = np.array([[*p["point"], *p["normal"], p["friction"]] for p in scene.get("plane", [])],
                      dtype=np.float64).reshape(-1, 7)

    box_w, box_h = 3.0 * width / nw, 3.0 * height / nh
    paths, sphere_paths, plane_paths, mesh_paths, pin_paths = _motion(scene, positions, pinned, nw)
    wind = settings.get("wind")

    return Model(
        num_width_points=nw, num_height_points=nh, width=width, height=height,
        rest_positions=positions,
        mass=width * height * float(cloth["density"]) / nw / nh,
        pinned=pinned,
        gravity=np.asarray(settings["gravity"], dtype=np.float64),
        damping=substep_damping(float(cloth["damping"]), scene_substeps, substeps),
        frames_per_sec=float(settings["frames_per_sec"]),
        substeps=substeps,
        springs=pairs, spring_kinds=kinds, rest_lengths=rest, spring_ks=spring_ks,
        enabled_kinds=tuple(grid.KIND_NAMES[k] for k in range(3) if enabled[k]),
        direction_rest=_direction_rest(pairs, kinds, rest, nw, nh),
        direction_ks=kind_ks[direction_kinds],
        direction_active=kind_ks[direction_kinds] > 0,
        spheres=spheres, planes=planes, meshes=prepare_meshes(scene, meshes),
        thickness=float(cloth["thickness"]),
        self_collision=SelfCollision.from_scene(settings["self_collision"]),
        hash_box=np.array([box_w, box_h, max(box_w, box_h)]),
        triangles=grid.grid_triangles(nw, nh), uvs=grid.grid_uvs(nw, nh),
        paths=paths, sphere_paths=sphere_paths, plane_paths=plane_paths, mesh_paths=mesh_paths, pin_paths=pin_paths,
        wind=wind if wind is not None and float(wind.get("drag", 0.0)) > 0.0 else None,
    )
