"""`python scenes/models/make_table.py`: writes table.obj beside this file, the mesh of scenes/table.json.

A round pedestal table, made here from trimesh's primitives (so its licence is the project's): a top 0.7 m
across and 4 cm thick whose surface is at y = 0.55 m, a column and a foot, centred at x = z = 0 on the floor
(y = 0). Each part is a closed cylinder, so the solver knows the table's inside."""
from pathlib import Path

import numpy as np
import trimesh

TOP_RADIUS, TOP_THICKNESS, HEIGHT = 0.35, 0.04, 0.55


def cylinder(radius: float, height: float, bottom: float, sections: int) -> trimesh.Trimesh:
    """A closed cylinder about the y axis from y = bottom to bottom + height."""
    mesh = trimesh.creation.cylinder(radius=radius, height=height, sections=sections)  # about z, centred
    mesh.apply_transform(trimesh.transformations.rotation_matrix(-np.pi / 2, [1, 0, 0]))  # z -> y
    mesh.apply_translation([0.0, bottom + height / 2, 0.0])
    return mesh


def table() -> trimesh.Trimesh:
    parts = [cylinder(TOP_RADIUS, TOP_THICKNESS, HEIGHT - TOP_THICKNESS, 64),
             cylinder(0.04, HEIGHT - TOP_THICKNESS - 0.03, 0.03, 24),
             cylinder(0.2, 0.03, 0.0, 48)]
    return trimesh.util.concatenate(parts)


if __name__ == "__main__":
    out = Path(__file__).with_name("table.obj")
    mesh = table()
    text = trimesh.exchange.obj.export_obj(mesh, include_normals=False, include_texture=False,
                                           header="round pedestal table, scenes/models/make_table.py")
    out.write_text(text)
    print(f"{out}: {len(mesh.faces)} triangles, {len(mesh.vertices)} vertices, watertight {mesh.is_watertight}")
