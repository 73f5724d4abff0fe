"""`python -m tests.make_golden_images`: regenerate tests/golden/images/*.png, one per shader, and the OpenGL
version that drew them (mesa.json).

The scene is analytic (a cloth draped over a sphere above a plane, built here from formulas), not a simulated
log, so physics changes never move these pictures: they change only when shading does. Regenerate after an
intended shader change, look at every image, and say so in the commit."""
from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

IMAGE_DIR = Path(__file__).parent / "golden" / "images"
VERSION_FILE = IMAGE_DIR / "mesa.json"
SIZE = (160, 120)
MSAA = 4
GRID = 24
SPHERE = ((0.5, 0.2, 0.5), 0.2)
PLANE = ((0.0, 0.0, 0.0), (0.0, 1.0, 0.0))


def grid_topology(nw: int, nh: int):
    """Triangles and uvs of the cloth grid (index = y * nw + x), wound so a flat cloth faces +y."""
    y, x = np.divmod(np.arange((nw - 1) * (nh - 1)), nw - 1)
    a = y * nw + x
    tris = np.stack([np.stack([a, a + nw, a + 1], 1), np.stack([a + 1, a + nw, a + nw + 1], 1)], 1)
    vy, vx = np.divmod(np.arange(nw * nh), nw)
    uvs = np.stack([vx / (nw - 1), vy / (nh - 1)], 1)
    return tris.reshape(-1, 3).astype(np.uint32), uvs.astype(np.float32)


def grid_normals(positions, nw: int, nh: int) -> np.ndarray:
    grid = positions.reshape(nh, nw, 3)
    n = np.cross(np.gradient(grid, axis=0), np.gradient(grid, axis=1)).reshape(-1, 3)  # d/dv x d/du faces +y
    return (n / np.linalg.norm(n, axis=1, keepdims=True)).astype(np.float32)


def flat_cloth(nw: int = 17, nh: int = 17, height: float = 1.0):
    """The reference's horizontal start: y = height over x, z in [0, 1]."""
    vy, vx = np.divmod(np.arange(nw * nh), nw)
    positions = np.stack([vx / (nw - 1), np.full(nw * nh, height), vy / (nh - 1)], 1).astype(np.float32)
    normals = np.tile(np.float32([0, 1, 0]), (nw * nh, 1))
    return positions, normals


def draped_cloth(n: int = GRID):
    """A cloth resting on SPHERE: a dome on top, eight soft folds falling towards the corners."""
    vy, vx = np.divmod(np.arange(n * n), n)
    u, v = vx / (n - 1) - 0.5, vy / (n - 1) - 0.5
    r = np.hypot(u, v)
    angle = np.arctan2(v, u)
    pull = 0.78 + 0.05 * np.cos(8 * angle)  # the hanging cloth draws in, unevenly
    x, z = 0.5 + u * pull, 0.5 + v * pull
    top = 0.2 + np.sqrt(np.clip(0.2 ** 2 - (r * pull) ** 2, 0, None))  # resting on the sphere's cap
    hang = 0.4 - 1.2 * np.clip(r - 0.12, 0, None) ** 1.2 + 0.03 * np.cos(8 * angle) * np.clip(r - 0.12, 0, None)
    y = np.clip(np.where(r < 0.12, top, hang), 0.004, None)  # the corners pool on the plane
    positions = np.stack([x, y, z], 1).astype(np.float32)
    return positions, grid_normals(positions, n, n)


def golden_camera():
    from render.camera import reference_camera
    positions, _ = draped_cloth()
    return reference_camera(positions, 1.0, phi=72.0)


def golden_renderer(ctx=None):
    from render.renderer import Renderer
    renderer = Renderer(*SIZE, msaa=MSAA, ctx=ctx)
    tris, uvs = grid_topology(GRID, GRID)
    renderer.set_cloth(GRID, GRID, tris, uvs)
    renderer.set_objects([SPHERE], [PLANE])
    positions, normals = draped_cloth()
    renderer.update_cloth(positions, normals)
    return renderer


def golden_shading():
    """The uniforms the images were drawn with, spelled out: the reference's (render.renderer.ShadingSettings'
    defaults), bump and displacement at normal scaling 2 and height scaling 0.1, not `clothsim render`'s
    write-up defaults (100 and 0.03), so a change of either default never moves these images."""
    from render.renderer import ShadingSettings
    return ShadingSettings(normal_scaling=2.0, height_scaling=0.1)


def golden_images(renderer) -> dict:
    from render.renderer import SHADERS
    return {shader: renderer.draw(shader, golden_camera(), golden_shading()) for shader in SHADERS}


def main() -> int:
    from PIL import Image

    from render.context import gl_version
    IMAGE_DIR.mkdir(parents=True, exist_ok=True)
    renderer = golden_renderer()
    for shader, image in golden_images(renderer).items():
        Image.fromarray(image).save(IMAGE_DIR / f"{shader}.png", optimize=True)
    info = {"GL_VERSION": gl_version(renderer.ctx), "GL_RENDERER": renderer.ctx.info["GL_RENDERER"],
            "size": list(SIZE), "msaa": MSAA}
    VERSION_FILE.write_text(json.dumps(info, indent=2) + "\n")
    print(f"wrote {len(list(IMAGE_DIR.glob('*.png')))} images to {IMAGE_DIR} ({info['GL_VERSION']})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
