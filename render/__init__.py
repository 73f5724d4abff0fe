"""Headless re-shading of cloth frames with moderngl: takes arrays (positions, normals, grid topology) and
returns images. Never reads logs and never imports the simulator; `pipeline.render` joins it to a log."""
from render.camera import VIEWS, Camera, reference_camera
from render.context import RenderContextError, create_context, gl_version
from render.renderer import PHONG_PARTS, SHADERS, SPRING_KINDS, Renderer, ShadingSettings

__all__ = ["Camera", "VIEWS", "reference_camera", "RenderContextError", "create_context", "gl_version",
           "Renderer", "ShadingSettings", "SHADERS", "PHONG_PARTS", "SPRING_KINDS"]
