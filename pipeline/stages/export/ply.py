"""PLY: a folder with one binary little-endian frame_NNNNN.ply per exported frame (NNNNN = the log frame).

Each vertex holds x, y, z (metres, y-up), nx, ny, nz and s, t (the topology's uvs) as float32; each face a
uchar count of 3 and three int indices. Blender, Houdini, MeshLab and trimesh read it. The vertex block is one
numpy record array a frame; the faces are encoded once."""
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


def header(vertices: int, faces: int, comment: str) -> bytes:
    props = "".join(f"property float {name}\n" for name in VERTEX.names)
    return (f"ply\nformat binary_little_endian 1.0\ncomment {comment}\nelement vertex {vertices}\n{props}"
            f"element face {faces}\nproperty list uchar int vertex_indices\nend_header\n").encode()


def write(log, frames: range, folder, tick) -> None:
    topology = log.topology
    n, m = topology.num_vertices, len(topology.triangles)
    faces = np.empty(m, FACE)
    faces["count"], faces["vertex_indices"] = 3, topology.triangles
    face_bytes = faces.tobytes()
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
