"""Render frames/s on this machine (llvmpipe without a GPU): a 64x64 cloth draped over a sphere above a plane,
phong, at 512x512 and 1024x800, with and without 4x MSAA, the readback to numpy included. One renderer (one
context) draws every frame, as `clothsim render` does; the cloth is re-uploaded each frame."""
from __future__ import annotations

import time

import numpy as np

GRID = 64
SIZES = ((512, 512), (1024, 800))
SAMPLES = (0, 4)


def _cloth_frames(count: int):
    """Slightly different drapes per frame, so each frame's upload is real work."""
    from tests.make_golden_images import draped_cloth
    positions, normals = draped_cloth(GRID)
    for i in range(count):
        wobble = np.float32(0.002 * np.sin(i))
        yield positions + [0, wobble, 0], normals


def run(quick: bool = False) -> dict:
    from render.camera import reference_camera
    from render.context import create_context, gl_version
    from render.renderer import Renderer
    from tests.make_golden_images import PLANE, SPHERE, draped_cloth, grid_topology

    ctx = create_context()
    frames = 10 if quick else 40
    tris, uvs = grid_topology(GRID, GRID)
    camera = reference_camera(draped_cloth(GRID)[0], 1.0, phi=72.0)
    results = {"gl": gl_version(ctx), "renderer": ctx.info["GL_RENDERER"], "mesh": f"{GRID}x{GRID}",
               "shader": "phong", "frames_per_sec": {}}
    for width, height in SIZES:
        for msaa in SAMPLES:
            renderer = Renderer(width, height, msaa=msaa, ctx=ctx)
            renderer.set_cloth(GRID, GRID, tris, uvs)
            renderer.set_objects([SPHERE], [PLANE])
            renderer.render(*draped_cloth(GRID), "phong", camera)  # compile and warm up
            started = time.perf_counter()
            for positions, normals in _cloth_frames(frames):
                renderer.render(positions, normals, "phong", camera)
            rate = frames / (time.perf_counter() - started)
            renderer.release()
            key = f"{width}x{height}_msaa{msaa}"
            results["frames_per_sec"][key] = round(rate, 1)
            print(f"render {key:>18}: {rate:7.1f} frames/s", flush=True)
    from PIL import Image
    image = np.zeros((800, 1024, 3), np.uint8)
    import io
    started = time.perf_counter()
    Image.fromarray(image).save(io.BytesIO(), format="png", compress_level=3)
    results["png_encode_ms_1024x800_blank"] = round(1000 * (time.perf_counter() - started), 1)
    return results
