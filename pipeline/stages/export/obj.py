"""OBJ: a folder with one frame_NNNNN.obj per exported frame (NNNNN = the log frame) and one cloth.mtl, and
beside them one mesh_N.obj per mesh collider (its world-space `v` and `f`, once: it does not move).

Each file holds the cloth at that frame: `v` (metres, y-up), `vt` (the topology's uvs), `vn` (the logged
normals) and `f v/vt/vn` triangles, all indexed alike. Numbers have 6 decimals (a micrometre), formatted by
numpy (text.py); the parts that do not change between frames are formatted once."""
from __future__ import annotations

import numpy as np

from pipeline.stages.export import text
from pipeline.stages.export.frames import read_frame

SUFFIX = ""  # a folder
DECIMALS = 6
MATERIAL = "cloth.mtl"
MTL = b"""# clothsim cloth material
newmtl cloth
Kd 0.8 0.25 0.2
Ka 0 0 0
Ks 0.1 0.1 0.1
Ns 10
d 1
illum 2
"""


def check_available() -> None:
    """numpy is all it needs."""


def file_name(frame: int) -> str:
    return f"frame_{frame:05d}.obj"


def faces(triangles: np.ndarray) -> bytes:
    """`f a/a/a b/b/b c/c/c` lines, 1-based: position, uv and normal share the vertex's index."""
    cols = []
    for k in range(3):
        index = text.number_rows(triangles[:, k].astype(np.float64) + 1, 0)
        if k:
            cols.append(" ")
        cols += [index, "/", index, "/", index]
    return text.lines("f ", cols, separator="")


def write(log, frames: range, folder, tick) -> None:
    topology = log.topology
    head = f"# clothsim export of {log.path.name}, frame {{frame}} (t = {{t:.6f}} s)\nmtllib {MATERIAL}\no cloth\n"
    uvs = text.vectors("vt ", topology.uvs, DECIMALS)
    tail = b"usemtl cloth\ns off\n" + faces(topology.triangles)
    (folder / MATERIAL).write_bytes(MTL)
    for collider in (c for c in log.colliders if c.kind == "mesh"):
        with open(folder / f"mesh_{collider.index}.obj", "wb") as f:
            f.write(f"# clothsim export of {log.path.name}: collider {collider.name} ({collider.file}), "
                    f"{collider.num_triangles} triangles\no {collider.name.replace('[', '_').rstrip(']')}\n".encode())
            f.write(text.vectors("v ", collider.vertices, DECIMALS))
            f.write(text.lines("f ", [text.number_rows(collider.triangles[:, 0].astype(np.float64) + 1, 0), " ",
                                      text.number_rows(collider.triangles[:, 1].astype(np.float64) + 1, 0), " ",
                                      text.number_rows(collider.triangles[:, 2].astype(np.float64) + 1, 0)],
                               separator=""))
    for index in frames:
        frame = read_frame(log, index)
        with open(folder / file_name(index), "wb") as f:
            f.write(head.format(frame=index, t=frame.sim_time).encode())
            f.write(text.vectors("v ", frame.positions, DECIMALS))
            f.write(uvs)
            f.write(text.vectors("vn ", frame.normals, DECIMALS))
            f.write(tail)
        tick()
