"""Collider meshes: a scene's `mesh` entries read from their files and placed in the world.

OBJ, PLY and STL are read with trimesh, USD (.usd, .usda, .usdc) with pxr when the `usd` extra is installed;
a PLY of triangle strips (a `tristrips` element, as in older scans such as Cyberware's), which trimesh reads as
no faces, with plyfile.
A mesh is placed by scale, then rotation (degrees about x, then y, then z, fixed axes), then origin. `sim`
never sees a file: the simulate stage hands it the world-space arrays that `scene_meshes` returns.

A loaded scene's entry keeps `file` as written and gains `resolved_file`, its absolute path (relative to the
checkout, "scenes/models/table.obj", for the built-in scenes' meshes, so their logs are the same on every
machine), so a scene dict shipped to another process (a sweep's or a study's worker) still finds the file; the
scene dict stays plain JSON for the log. Meshes read are cached per process by path, size, mtime and transform.
"""
from __future__ import annotations

import math
from functools import lru_cache
from pathlib import Path

import numpy as np

CHECKOUT = Path(__file__).resolve().parent.parent  # where "scenes/..." of a built-in scene's mesh is
BUILTIN_MODELS = CHECKOUT / "scenes"
MAX_TRIANGLES = 2_000_000  # per mesh: a 2M-triangle collider and its build peak at about 1.3 GB
MAX_COORDINATE = 1e6  # metres from the origin, in world space: the log keeps float32 vertices, 6 cm apart there
TRIMESH_SUFFIXES = (".obj", ".ply", ".stl")
USD_SUFFIXES = (".usd", ".usda", ".usdc")
SUFFIXES = TRIMESH_SUFFIXES + USD_SUFFIXES
DEFAULTS = {"scale": 1.0, "rotation": [0.0, 0.0, 0.0], "origin": [0.0, 0.0, 0.0]}


class MeshFileError(ValueError):
    """A mesh file that cannot be used; the message says why (the caller names the scene and key)."""


def rotation_matrix(degrees) -> np.ndarray:
    """Rotation about x, then y, then z (fixed axes): R = Rz Ry Rx."""
    ax, ay, az = (math.radians(float(d)) for d in degrees)
    cx, sx, cy, sy, cz, sz = math.cos(ax), math.sin(ax), math.cos(ay), math.sin(ay), math.cos(az), math.sin(az)
    rx = np.array([[1, 0, 0], [0, cx, -sx], [0, sx, cx]])
    ry = np.array([[cy, 0, sy], [0, 1, 0], [-sy, 0, cy]])
    rz = np.array([[cz, -sz, 0], [sz, cz, 0], [0, 0, 1]])
    return rz @ ry @ rx


def place(vertices: np.ndarray, scale, rotation, origin) -> np.ndarray:
    """Scale, then rotate, then translate (file space -> world space). Identity steps are skipped, so a mesh
    placed as is keeps its file's numbers exactly."""
    out = np.asarray(vertices, dtype=np.float64)
    scale = np.broadcast_to(np.asarray(scale, dtype=np.float64), (3,))
    if np.any(scale != 1.0):
        out = out * scale
    if any(float(d) != 0.0 for d in rotation):
        out = out @ rotation_matrix(rotation).T
    if any(float(c) != 0.0 for c in origin):
        out = out + np.asarray(origin, dtype=np.float64)
    return np.ascontiguousarray(out)


def _binary_stl_problem(path: Path) -> str | None:
    """Why an STL that is not ASCII (no "facet" or "endsolid" in its first 64 kB) cannot be a whole binary
    one: its size must be 84 bytes plus 50 per triangle of the header's count. trimesh reads such a file as
    ASCII and fails for a reason that names neither (a missing text-encoding module, here)."""
    with path.open("rb") as f:
        head = f.read(1 << 16)
    if b"facet" in head or b"endsolid" in head:
        return None
    size = path.stat().st_size
    if size < 84:
        return f"{size} bytes: too short for a binary STL (84 bytes of header and count)"
    count = int.from_bytes(head[80:84], "little")
    if size != 84 + 50 * count:
        return (f"a binary STL whose header gives {count} triangles ({84 + 50 * count} bytes), but the file has "
                f"{size} bytes: truncated, or not an STL")
    return None


def _read_trimesh(path: Path):
    import trimesh
    problem = _binary_stl_problem(path) if path.suffix.lower() == ".stl" else None
    if problem is not None:
        raise MeshFileError(problem)
    try:
        loaded = trimesh.load(str(path), force="mesh", process=False)
    except IndexError as exc:
        raise MeshFileError(f"a face indexes a vertex the file does not have ({exc})") from None
    except Exception as exc:  # trimesh raises many kinds on a malformed file
        raise MeshFileError(f"cannot read as {path.suffix[1:].upper()}: {exc.__class__.__name__}: "
                            f"{str(exc).splitlines()[0] if str(exc) else 'malformed'}") from None
    vertices = np.asarray(getattr(loaded, "vertices", np.zeros((0, 3))), dtype=np.float64).reshape(-1, 3)
    faces = np.asarray(getattr(loaded, "faces", np.zeros((0, 3))), dtype=np.int64).reshape(-1, 3)
    if faces.shape[0] == 0 and path.suffix.lower() == ".ply":
        return _read_ply_strips(path)
    return vertices, faces


def _read_ply_strips(path: Path):
    """A PLY's vertices and its `tristrips` element as triangles (none: no triangles)."""
    import plyfile
    try:
        ply = plyfile.PlyData.read(str(path))
    except Exception as exc:  # plyfile raises its own PlyParseError and numpy's errors on a malformed file
        raise MeshFileError(f"cannot read as PLY: {exc.__class__.__name__}: {str(exc).splitlines()[0]}") from None
    names = [element.name for element in ply.elements]
    if ("vertex" not in names or "tristrips" not in names or
            not {"x", "y", "z"} <= set(ply["vertex"].data.dtype.names) or
            "vertex_indices" not in ply["tristrips"].data.dtype.names):
        return np.zeros((0, 3)), np.zeros((0, 3), dtype=np.int64)
    vertices = np.column_stack([np.asarray(ply["vertex"][axis], dtype=np.float64) for axis in "xyz"])
    rows = [np.asarray(row, dtype=np.int64) for row in ply["tristrips"]["vertex_indices"]]
    return vertices, strips_to_triangles(np.concatenate([np.append(row, -1) for row in rows]) if rows else
                                         np.zeros(0, dtype=np.int64))


def strips_to_triangles(indices: np.ndarray) -> np.ndarray:
    """Triangle strips, one after another with -1 between them, as (T, 3) triangles: each window of three in a
    strip is a triangle, every second one turned so that the strip keeps one winding; the degenerate ones a
    strip uses to turn corners or join pieces are left out."""
    indices = np.asarray(indices, dtype=np.int64)
    if indices.size < 3:
        return np.zeros((0, 3), dtype=np.int64)
    window = np.stack([indices[:-2], indices[1:-1], indices[2:]], axis=1)
    positions = np.arange(indices.size)
    last_restart = np.maximum.accumulate(np.where(indices < 0, positions, -1))  # at or before each position
    odd = (positions[:-2] - last_restart[:-2] - 1) % 2 == 1
    triangles = np.where(odd[:, None], window[:, [1, 0, 2]], window)
    keep = ((window >= 0).all(axis=1) & (triangles[:, 0] != triangles[:, 1]) & (triangles[:, 1] != triangles[:, 2])
            & (triangles[:, 0] != triangles[:, 2]))
    return np.ascontiguousarray(triangles[keep])


def _read_usd(path: Path):
    try:
        from pxr import Usd, UsdGeom
    except ImportError:
        raise MeshFileError("reading USD needs the usd extra: pip install 'clothsim[usd]'") from None
    try:
        stage = Usd.Stage.Open(str(path))
    except Exception as exc:  # pxr.Tf.ErrorException, its text a list of "Error in ... : 'why'" lines
        raise MeshFileError(f"cannot read as USD: {_usd_reason(str(exc))}") from None
    if stage is None:
        raise MeshFileError("cannot read as USD")
    cache = UsdGeom.XformCache()
    vertices, faces, offset = [], [], 0
    for prim in stage.Traverse():
        if not prim.IsA(UsdGeom.Mesh):
            continue
        mesh = UsdGeom.Mesh(prim)
        points = np.asarray(mesh.GetPointsAttr().Get() or [], dtype=np.float64).reshape(-1, 3)
        counts = np.asarray(mesh.GetFaceVertexCountsAttr().Get() or [], dtype=np.int64)
        indices = np.asarray(mesh.GetFaceVertexIndicesAttr().Get() or [], dtype=np.int64)
        if counts.sum() != indices.size:
            raise MeshFileError(f"{prim.GetPath()}: faceVertexCounts sum to {counts.sum()}, "
                                f"faceVertexIndices has {indices.size}")
        world = np.asarray(cache.GetLocalToWorldTransform(prim), dtype=np.float64)  # row vectors: p' = p M
        points = np.hstack([points, np.ones((len(points), 1))]) @ world
        starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
        for start, count in zip(starts, counts):  # a polygon as a fan of triangles
            for k in range(1, count - 1):
                faces.append((indices[start] + offset, indices[start + k] + offset, indices[start + k + 1] + offset))
        vertices.append(points[:, :3])
        offset += len(points)
    if not vertices:
        return np.zeros((0, 3)), np.zeros((0, 3), dtype=np.int64)
    return np.vstack(vertices), np.asarray(faces, dtype=np.int64).reshape(-1, 3)


def _usd_reason(text: str) -> str:
    """The first reason in a pxr error's text, without the C++ function and source line before it."""
    for line in text.splitlines():
        line = line.strip()
        if line:
            return line.rsplit(" : ", 1)[-1].strip("'") if " : " in line else line
    return "malformed"


def check_arrays(vertices: np.ndarray, triangles: np.ndarray, limit: int = MAX_TRIANGLES) -> None:
    if triangles.shape[0] == 0:
        raise MeshFileError("has no triangles")
    if triangles.shape[0] > limit:
        raise MeshFileError(f"has {triangles.shape[0]} triangles, more than the limit of {limit}")
    if not np.isfinite(vertices).all():
        bad = int(np.flatnonzero(~np.isfinite(vertices).all(axis=1))[0])
        raise MeshFileError(f"vertex {bad} is not finite ({vertices[bad].tolist()})")
    if triangles.min() < 0 or triangles.max() >= vertices.shape[0]:
        bad = int(np.flatnonzero((triangles < 0).any(axis=1) | (triangles >= vertices.shape[0]).any(axis=1))[0])
        raise MeshFileError(f"triangle {bad} indexes vertex {triangles[bad].tolist()}, the mesh has "
                            f"{vertices.shape[0]} vertices")


def read_mesh(path: Path, limit: int = MAX_TRIANGLES) -> tuple[np.ndarray, np.ndarray]:
    """(vertices (V, 3) float64, triangles (T, 3) int64) of a mesh file, checked; MeshFileError says why not."""
    suffix = path.suffix.lower()
    if suffix not in SUFFIXES:
        raise MeshFileError(f"unknown mesh format '{path.suffix}' (one of {', '.join(SUFFIXES)})")
    if not path.is_file():
        raise MeshFileError("no such file" if not path.exists() else "not a file")
    try:
        with open(path, "rb"):
            pass
    except OSError as exc:
        raise MeshFileError(f"cannot read: {exc.strerror or exc}") from None
    vertices, triangles = _read_usd(path) if suffix in USD_SUFFIXES else _read_trimesh(path)
    check_arrays(vertices, triangles, limit)
    return vertices, triangles


@lru_cache(maxsize=8)
def _placed(path: str, size: int, mtime_ns: int, scale, rotation, origin):
    vertices, triangles = read_mesh(Path(path))
    placed = place(vertices, scale, rotation, origin)
    far = np.abs(placed).max(axis=1)
    if not (far <= MAX_COORDINATE).all():  # (NaN and infinity included)
        bad = int(np.flatnonzero(~(far <= MAX_COORDINATE))[0])
        raise MeshFileError(f"placed by its scale, rotation and origin, vertex {bad} is at {placed[bad].tolist()}, "
                            f"beyond {MAX_COORDINATE:g} m of the origin")
    if not _has_area(placed, triangles):  # the cloth would fall through it as if it were not there
        raise MeshFileError(f"has no triangle of non-zero area ({triangles.shape[0]}, each a line or a point)")
    placed.setflags(write=False)
    triangles.setflags(write=False)
    return placed, triangles


def _has_area(vertices: np.ndarray, triangles: np.ndarray, first: int = 1024) -> bool:
    """Whether some triangle has a non-zero area: the first few answer for nearly every mesh (all of a 269k
    scan's took 30-40 ms)."""
    for part in (triangles[:first], triangles[first:]):
        a, b, c = (vertices[part[:, k]] for k in range(3))
        if np.cross(b - a, c - a).any():
            return True
    return False


def _frozen(value):
    return tuple(value) if isinstance(value, list) else value


def load_mesh(entry: dict) -> tuple[np.ndarray, np.ndarray]:
    """World-space (vertices, triangles) of a normalised `mesh` entry (one that has `resolved_file`);
    read-only arrays, shared by every caller in this process."""
    path = CHECKOUT / entry["resolved_file"]  # an absolute resolved_file stays itself
    try:
        stat = path.stat()
        key = (stat.st_size, stat.st_mtime_ns)
    except OSError:
        key = (-1, -1)  # read_mesh says why
    return _placed(str(path), *key, _frozen(entry["scale"]), _frozen(entry["rotation"]), _frozen(entry["origin"]))


def normalise_entry(entry: dict, base: Path) -> dict:
    """Fill the transform's defaults and resolve `file` against `base` (the scene file's folder)."""
    for key, value in DEFAULTS.items():
        entry.setdefault(key, list(value) if isinstance(value, list) else value)
    path = Path(entry["file"]).expanduser()
    resolved = (path if path.is_absolute() else base / path).resolve()
    builtin = resolved.is_relative_to(BUILTIN_MODELS)
    entry["resolved_file"] = str(resolved.relative_to(CHECKOUT)) if builtin else str(resolved)
    return entry


def scene_meshes(scene: dict) -> list[tuple[np.ndarray, np.ndarray]]:
    """Every `mesh` entry of a loaded scene as world-space (vertices, triangles), in the scene's order."""
    return [load_mesh(entry) for entry in scene.get("mesh", [])]
