"""Mesh colliders as replay and render draw them: a little inside their true surface.

The cloth resting on a mesh is a net of flat triangles between masses that sit SURFACE_OFFSET above it, so the
true surface pokes through the triangles' middles (z-fighting specks, rings on a curved mesh), and a fold over
a sharp edge cuts the corner by up to about a third of the grid spacing. Drawn inset along its vertex normals by
half the cloth's grid spacing (at least 0.5 % of the cloth's size), the mesh stays under the cloth on it."""
from __future__ import annotations

import numpy as np


def mesh_inset(log) -> float:
    cloth = log.scene["cloth"]
    nw, nh = log.topology.num_width_points, log.topology.num_height_points
    spacing = max(cloth["width"] / max(nw - 1, 1), cloth["height"] / max(nh - 1, 1))
    return max(spacing / 2.0, 0.005 * max(cloth["width"], cloth["height"]))


def drawn_meshes(log) -> list:
    """(name, vertices, triangles, vertex normals) of each mesh collider, vertices inset (float32)."""
    inset, out = mesh_inset(log), []
    for collider in log.colliders:
        if collider.kind != "mesh":
            continue
        normals = collider.vertex_normals()
        vertices = (collider.vertices - inset * normals).astype(np.float32)
        out.append((collider.name, vertices, collider.triangles, normals))
    return out
