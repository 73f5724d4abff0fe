"""PLY: a folder with one binary little-endian frame_NNNNN.ply per exported frame (NNNNN = the log frame).

Each vertex holds x, y, z (metres, y-up), nx, ny, nz and s, t (the topology's uvs) as float32; each face a
uchar count of 3 and three int indices. Blender, Houdini, MeshLab and trimesh read it. The vertex block is one
numpy record array a frame; the faces are encoded once. Beside the frames, one mesh_N.ply per mesh collider
(x, y, z and its triangles, world space, once: it does not move)."""
from __future__ import annotations

import numpy as np

from pipeline.stages.export.frames import read_frame

SUFFIX = ""  # a folder
VERTEX = np.dtype([("x", "<f4"), ("y", "<f4"), ("z", "<f4"), ("nx", "<f4"), ("ny", "<f4"), ("nz", "<f4"),
                   ("s", "<f4"), ("t", "<f4")])
FACE = np.dtype([("count", "u1"), ("vertex_indices", "<i4", (3,))])


def check_available() -> None:
    """numpy is all it needs."""


def file_name(frame: int) -> str:
    return f"frame_{frame:05d}.ply"


def header(vertices: int, faces: int, comment: str, names=VERTEX.names) -> bytes:
    props = "".join(f"property float {name}\n" for name in names)
    return (f"ply\nformat binary_little_endian 1.0\ncomment {comment}\nelement vertex {vertices}\n{props}"
            f"element face {faces}\nproperty list uchar int vertex_indices\nend_header\n").encode()


def write(log, frames: range, folder, tick) -> None:
    topology = log.topology
    n, m = topology.num_vertices, len(topology.triangles)
    faces = np.empty(m, FACE)
    faces["count"], faces["vertex_indices"] = 3, topology.triangles
    face_bytes = faces.tobytes()
    for collider in (c for c in log.colliders if c.kind == "mesh"):
        mesh_faces = np.empty(collider.num_triangles, FACE)
        mesh_faces["count"], mesh_faces["vertex_indices"] = 3, collider.triangles
        with open(folder / f"mesh_{collider.index}.ply", "wb") as f:
            f.write(header(len(collider.vertices), collider.num_triangles,
                           f"clothsim export of {log.path.name}: collider {collider.name} ({collider.file})", ("x", "y", "z")))
            f.write(np.ascontiguousarray(collider.vertices, dtype="<f4").tobytes())
            f.write(mesh_faces.tobytes())
    vertices = np.empty(n, VERTEX)
    vertices["s"], vertices["t"] = topology.uvs[:, 0], topology.uvs[:, 1]
    for index in frames:
        frame = read_frame(log, index)
        for k, (p, q) in enumerate((("x", "nx"), ("y", "ny"), ("z", "nz"))):
            vertices[p], vertices[q] = frame.positions[:, k], frame.normals[:, k]
        with open(folder / file_name(index), "wb") as f:
            f.write(header(n, m, f"clothsim export of {log.path.name}, frame {index} (t = {frame.sim_time:.6f} s)"))
            f.write(vertices.tobytes())
            f.write(face_bytes)
        tick()
