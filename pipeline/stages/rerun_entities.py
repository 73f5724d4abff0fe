"""What a replayed log becomes in rerun: entity paths, the static scene (topology, colliders, settings) and the
per-frame columns (cloth vertices, pinned masses, solver figures) sent a batch of frames at a time."""
from __future__ import annotations

import json

import numpy as np
import rerun as rr

from pipeline.stages.collider_meshes import drawn_meshes
from pipeline.stages.collider_motion import moving_colliders
from pipeline.stages.rerun_motion import log_moving_static, send_poses

WORLD = "/world"
CLOTH = "/world/cloth"
PINNED = "/world/pinned"
SPHERES = "/world/spheres"
PLANES = "/world/planes"
MESHES = "/world/meshes"  # one entity per mesh collider: /world/meshes/mesh_0, ...
SCENE_DOCUMENT = "/scene"
FRAME_TIMELINE, TIME_TIMELINE = "frame", "sim_time"

# /solver/stats field -> scalar entity; fields sharing a parent are drawn in one plot
STAT_SERIES = {
    "kinetic_energy": "/solver/kinetic_energy",
    "max_strain": "/solver/max_strain",
    "object_contacts": "/solver/contacts/object",
    "self_contacts": "/solver/contacts/self",
    "constraint_corrections": "/solver/constraint_corrections",
    "wall_time": "/solver/wall_time",
}
PLOTS = [("kinetic energy", "/solver/kinetic_energy"), ("max strain", "/solver/max_strain"),
         ("contacts", "/solver/contacts"), ("constraint corrections", "/solver/constraint_corrections"),
         ("wall time per frame (s)", "/solver/wall_time")]

CLOTH_COLOR = (70, 130, 220)
COLLIDER_COLOR = (170, 170, 170)
PINNED_COLOR = (230, 60, 40)
PLANE_HALF_SIZE = 1.0  # twice the cloth's unit width, so the cloth lands well inside it
STRETCH = 1.1  # Provot's limit: how long a spring may get
LIVE = "running"  # the run status a live view gives a log whose run has not ended


def log_static(rec: rr.RecordingStream, log, cloth_center: np.ndarray) -> None:
    """Everything that does not change over the run. Vertex positions are never here: static data of a component
    hides all its temporal values, so the cloth would freeze at one frame."""
    topology = log.topology
    rec.log(WORLD, rr.ViewCoordinates.RIGHT_HAND_Y_UP, static=True)
    rec.log(CLOTH, rr.Mesh3D.from_fields(triangle_indices=topology.triangles, vertex_texcoords=topology.uvs,
                                         albedo_factor=CLOTH_COLOR), static=True)
    if len(topology.pinned):
        rec.log(PINNED, rr.Points3D.from_fields(radii=0.012, colors=PINNED_COLOR), static=True)
    moving = set(moving_colliders(log.scene))  # drawn under /world/moving, each with a pose per frame
    shapes = {}
    spheres = log.scene.get("sphere") or []
    if spheres:
        inset = collider_inset(log)
        for i, s in enumerate(spheres):
            shapes[f"sphere[{i}]"] = rr.Ellipsoids3D(centers=[s["origin"]],
                                                     radii=[max(s["radius"] - inset, 0.5 * s["radius"])],
                                                     colors=COLLIDER_COLOR, fill_mode="solid")
        still = [s for i, s in enumerate(spheres) if f"sphere[{i}]" not in moving]
        if still:
            rec.log(SPHERES, rr.Ellipsoids3D(centers=[s["origin"] for s in still],
                                             radii=[max(s["radius"] - inset, 0.5 * s["radius"]) for s in still],
                                             colors=COLLIDER_COLOR, fill_mode="solid"), static=True)
    planes = log.scene.get("plane") or []
    if planes:
        for i, plane in enumerate(planes):
            if f"plane[{i}]" in moving:
                vertices, normals, triangles = plane_quads([plane], cloth_center, collider_inset(log))
                shapes[f"plane[{i}]"] = rr.Mesh3D(vertex_positions=vertices, vertex_normals=normals,
                                                  triangle_indices=triangles, albedo_factor=(*COLLIDER_COLOR, 200))
        still = [p for i, p in enumerate(planes) if f"plane[{i}]" not in moving]
        if still:
            vertices, normals, triangles = plane_quads(still, cloth_center, collider_inset(log))
            rec.log(PLANES, rr.Mesh3D(vertex_positions=vertices, vertex_normals=normals, triangle_indices=triangles,
                                      albedo_factor=(*COLLIDER_COLOR, 200)), static=True)
    for name, vertices, triangles, normals in drawn_meshes(log):
        mesh = rr.Mesh3D(vertex_positions=vertices, vertex_normals=normals, triangle_indices=triangles,
                         albedo_factor=COLLIDER_COLOR)
        if name in moving:
            shapes[name] = mesh
        else:
            rec.log(mesh_entity(name), mesh, static=True)
    log_moving_static(rec, log, shapes)
    for field, path in STAT_SERIES.items():
        rec.log(path, rr.SeriesLines(names=field.replace("_", " ")), static=True)
    log_document(rec, log)


def log_document(rec: rr.RecordingStream, log) -> None:
    """The scene and solver as text; a live view sends it again once its log is finalised."""
    rec.log(SCENE_DOCUMENT, rr.TextDocument(scene_markdown(log), media_type=rr.MediaType.MARKDOWN), static=True)


def mesh_entity(name: str) -> str:
    """mesh[0] -> /world/meshes/mesh_0"""
    return f"{MESHES}/{name.replace('[', '_').rstrip(']')}"


def collider_inset(log) -> float:
    """How far spheres are drawn inside and planes below their true surface, so the cloth resting on them
    covers them whole: the cloth's triangles are chords between masses that sit on the surface, and a sphere
    drawn at its true radius pokes through their middles as specks (z-fighting). The inset is the depth of a
    stretched triangle's middle below the smallest sphere (its diagonal's sag) with a 20 % margin, and at least
    0.5 % of the cloth's size."""
    cloth = log.scene["cloth"]
    nw, nh = log.topology.num_width_points, log.topology.num_height_points
    diagonal = STRETCH * float(np.hypot(cloth["width"] / max(nw - 1, 1), cloth["height"] / max(nh - 1, 1)))
    radii = [float(s["radius"]) for s in log.scene.get("sphere") or [] if s["radius"] > 0]
    sag = diagonal ** 2 / (8 * min(radii)) if radii else 0.0
    return max(1.2 * sag, 0.005 * max(cloth["width"], cloth["height"]))


def plane_quads(planes: list, center: np.ndarray, inset: float = 0.0):
    """One square per plane, centred under the cloth (the plane's point may be anywhere on it) and `inset`
    below it, wound so its face normal is the plane's normal."""
    vertices, normals, triangles = [], [], []
    for i, plane in enumerate(planes):
        n = np.asarray(plane["normal"], dtype=np.float64)
        n /= np.linalg.norm(n)
        point = np.asarray(plane["point"], dtype=np.float64)
        c = center - np.dot(center - point, n) * n - inset * n
        helper = np.array([1.0, 0.0, 0.0]) if abs(n[0]) < 0.9 else np.array([0.0, 0.0, 1.0])
        u = np.cross(n, helper)
        u /= np.linalg.norm(u)
        v = np.cross(n, u)  # (u, v, n) right-handed: u x v = n
        h = PLANE_HALF_SIZE
        vertices += [c + h * (-u - v), c + h * (u - v), c + h * (u + v), c + h * (-u + v)]
        normals += [n] * 4
        triangles += [(4 * i, 4 * i + 1, 4 * i + 2), (4 * i, 4 * i + 2, 4 * i + 3)]
    return (np.asarray(vertices, np.float32), np.asarray(normals, np.float32), np.asarray(triangles, np.uint32))


def scene_markdown(log) -> str:
    run = log.run or {}
    state = ("being written (a live view)" if run.get("status") == LIVE else
             "recovered from an unfinished log" if log.recovered else "finalised")
    cloth, solver = log.scene["cloth"], log.solver
    colliders = [f"{len(log.scene.get(k) or [])} {k}{'s' if len(log.scene.get(k) or []) != 1 else ''}"
                 for k in ("sphere", "plane")]
    colliders += [f"{c.name} `{c.file}` ({c.num_triangles} triangles)" for c in log.colliders if c.kind == "mesh"]
    lines = [f"# {log.path.name}", "",
             f"- source: `{log.source}`",
             f"- cloth: {log.topology.num_width_points} x {log.topology.num_height_points} masses, "
             f"{cloth['width']:g} x {cloth['height']:g} m, ks {cloth['ks']:g} N/m, density {cloth['density']:g}, "
             f"damping {cloth['damping']:g} %, {len(log.topology.pinned)} pinned; {', '.join(colliders)}",
             f"- solver: {solver.get('integrator', '?')}, {solver.get('substeps', '?')} substeps a frame, "
             f"self-collision {solver.get('self_collision', '?')}",
             f"- frames: {log.frame_count} at {log.frames_per_sec:g} frames/s ({log.duration:.3f} s simulated)",
             f"- log: {state}; run status: {run.get('status', 'unknown')}"
             + (f" ({run['reason']})" if run.get("reason") else "")
             + (f"; kernels loaded in {float(run['warm_up_s']):.2f} s before frame 0 (not in any frame's wall time)"
                if run.get("warm_up_s") else ""),
             "- versions: " + ", ".join(f"{k} {v}" for k, v in log.versions.items() if v)]
    lines += [f"- warning: {w}" for w in log.warnings]
    lines += ["", "## Scene", "```json", json.dumps(log.scene, indent=2, sort_keys=True), "```",
              "", "## Solver", "```json", json.dumps(log.solver, indent=2, sort_keys=True), "```"]
    return "\n".join(lines) + "\n"


def send_frames(rec: rr.RecordingStream, frames: list, stats: list, times_ns: list, pinned: np.ndarray,
                log=None) -> None:
    """One rerun chunk per entity for a batch of consecutive frames: far fewer calls than a log() per frame."""
    count = len(frames)
    indexes = [rr.TimeColumn(FRAME_TIMELINE, sequence=[f.frame for f in frames]),
               rr.TimeColumn(TIME_TIMELINE, duration=np.asarray(times_ns, dtype="timedelta64[ns]"))]
    vertices = frames[0].positions.shape[0]
    rec.send_columns(CLOTH, indexes, rr.Mesh3D.columns(
        vertex_positions=np.concatenate([f.positions for f in frames]),
        vertex_normals=np.concatenate([f.normals for f in frames])).partition([vertices] * count))
    if len(pinned):
        rec.send_columns(PINNED, indexes, rr.Points3D.columns(
            positions=np.concatenate([f.positions[pinned] for f in frames])).partition([len(pinned)] * count))
    for field, path in STAT_SERIES.items():
        rec.send_columns(path, indexes, rr.Scalars.columns(scalars=np.asarray([s[field] for s in stats], float)))
    if log is not None:  # the moving colliders' poses
        send_poses(rec, log, indexes, [f.frame for f in frames])
