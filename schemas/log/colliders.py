"""The /colliders message (schema version 3): every collider of a run, once, each under a stable name.

Order and names are the solver's: planes, spheres, then meshes, each in its scene order, named by scene key
and index ("plane[0]", "sphere[1]", "mesh[0]"). A log older than version 3 has no /colliders: its planes and
spheres are read from its scene (it cannot hold a mesh)."""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from schemas import messages
from schemas.log.format import TOPIC_COLLIDERS, LogContentError, f32_bytes, u32_bytes

PLANE, SPHERE, MESH = "plane", "sphere", "mesh"
_KINDS = (PLANE, SPHERE, MESH)  # the proto enum's values, in order


@dataclass
class Collider:
    name: str  # "mesh[0]": the scene key and index, stable for the run
    kind: str  # PLANE, SPHERE or MESH
    index: int  # in the scene's list of its kind
    friction: float
    center: tuple = ()  # sphere origin or plane point
    radius: float = 0.0  # sphere
    normal: tuple = ()  # plane
    vertices: np.ndarray = field(default_factory=lambda: np.zeros((0, 3), np.float32))  # mesh, world space
    triangles: np.ndarray = field(default_factory=lambda: np.zeros((0, 3), np.uint32))  # mesh
    file: str = ""  # mesh: as the scene names it
    closed: bool = False

    @property
    def num_triangles(self) -> int:
        return int(self.triangles.shape[0])

    def vertex_normals(self) -> np.ndarray:
        """(V, 3) float32 unit area-weighted vertex normals of a mesh, for shading."""
        v = self.vertices.astype(np.float64)
        t = self.triangles.astype(np.int64)
        face = np.cross(v[t[:, 1]] - v[t[:, 0]], v[t[:, 2]] - v[t[:, 0]])
        out = np.zeros_like(v)
        for k in range(3):
            np.add.at(out, t[:, k], face)
        length = np.linalg.norm(out, axis=1, keepdims=True)
        return np.divide(out, length, out=np.zeros_like(out), where=length > 0).astype(np.float32)


def from_scene(scene: dict, meshes=()) -> list:
    """Colliders of a loaded scene; `meshes`: (vertices, triangles, closed) per `mesh` entry, in order."""
    out = [Collider(f"plane[{i}]", PLANE, i, float(p["friction"]), center=tuple(p["point"]),
                    normal=tuple(p["normal"])) for i, p in enumerate(scene.get("plane") or [])]
    out += [Collider(f"sphere[{i}]", SPHERE, i, float(s["friction"]), center=tuple(s["origin"]),
                     radius=float(s["radius"])) for i, s in enumerate(scene.get("sphere") or [])]
    for i, (entry, mesh) in enumerate(zip(scene.get("mesh") or [], meshes)):
        vertices, triangles, closed = mesh
        out.append(Collider(f"mesh[{i}]", MESH, i, float(entry["friction"]),
                            vertices=np.asarray(vertices, dtype=np.float32).reshape(-1, 3),
                            triangles=np.asarray(triangles, dtype=np.uint32).reshape(-1, 3),
                            file=str(entry.get("file", "")), closed=bool(closed)))
    return out


def encode(colliders: list) -> bytes:
    wire = messages.WIRE["Colliders"]()
    for c in colliders:
        item = wire.colliders.add(name=c.name, kind=_KINDS.index(c.kind), index=c.index, friction=c.friction,
                                  radius=c.radius, file=c.file, closed=c.closed)
        item.center.extend(c.center)
        item.normal.extend(c.normal)
        if c.kind == MESH:
            item.vertices = f32_bytes(c.vertices, 3)
            item.triangles = u32_bytes(c.triangles)
            item.num_vertices, item.num_triangles = c.vertices.shape[0], c.triangles.shape[0]
    return wire.SerializeToString(deterministic=True)


def _fail(path, name, what):
    raise LogContentError(f"{path}: {TOPIC_COLLIDERS}: {name}: {what}")


def decode(path, data: bytes) -> list:
    """The colliders of a /colliders message, checked: array lengths, finite vertices, indices in range."""
    msg = messages.WIRE["Colliders"].FromString(data)
    out = []
    for item in msg.colliders:
        name = item.name or "(unnamed)"
        if item.kind >= len(_KINDS):
            _fail(path, name, f"kind {item.kind} is unknown")
        kind = _KINDS[item.kind]
        vertices, triangles = np.zeros((0, 3), np.float32), np.zeros((0, 3), np.uint32)
        if kind == MESH:
            nv, nt = int(item.num_vertices), int(item.num_triangles)
            if len(item.vertices) != nv * 12 or len(item.triangles) != nt * 12:
                _fail(path, name, f"vertices/triangles hold {len(item.vertices) // 4}/{len(item.triangles) // 4} "
                                  f"values, expected {nv} x 3 and {nt} x 3")
            vertices = np.frombuffer(item.vertices, dtype="<f4").reshape(nv, 3)
            triangles = np.frombuffer(item.triangles, dtype="<u4").reshape(nt, 3)
            if not np.isfinite(vertices.sum(dtype=np.float64)):
                _fail(path, name, "vertices hold NaN or infinity")
            if nt and int(triangles.max()) >= nv:
                _fail(path, name, f"triangles name vertex {int(triangles.max())} of a {nv}-vertex mesh")
        elif len(item.center) != 3 or (kind == PLANE and len(item.normal) != 3):
            _fail(path, name, "center/normal must have 3 values")
        out.append(Collider(name, kind, int(item.index), float(item.friction), center=tuple(item.center),
                            radius=float(item.radius), normal=tuple(item.normal), vertices=vertices,
                            triangles=triangles, file=item.file, closed=bool(item.closed)))
    return out
