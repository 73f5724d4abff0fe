"""One offscreen OpenGL renderer for many frames: the cloth (re-uploaded per frame), the colliders (spheres, planes,
meshes), eight cloth shaders and the colliders' own, compiled on first use, and an MSAA framebuffer resolved."""
from __future__ import annotations

import os
import re
import threading
from dataclasses import dataclass, field
from pathlib import Path

import moderngl
import numpy as np

from render import geometry, textures
from render.camera import Camera
from render.context import create_context
from render.geometry import SPRING_KINDS
from render.geometry import gl_matrix as _matrix, model_matrix as _model_matrix

SHADER_DIR = Path(__file__).with_name("shaders")
# shader name -> (vertex, fragment) files; displacement moves vertices, then shades like bump
PROGRAMS = {
    "normal": ("default.vert", "normal.frag"),
    "wireframe": ("default.vert", "wireframe.frag"),
    "diffuse": ("default.vert", "diffuse.frag"),
    "phong": ("default.vert", "phong.frag"),
    "texture": ("default.vert", "texture.frag"),
    "bump": ("default.vert", "bump.frag"),
    "displacement": ("displacement.vert", "bump.frag"),
    "mirror": ("default.vert", "mirror.frag"),
}
SHADERS = tuple(PROGRAMS)
COLLIDER_PROGRAM = ("default.vert", "collider.frag")  # every collider, whichever shader draws the cloth
PHONG_PARTS = ("all", "ambient", "diffuse", "specular")
TEXTURE_UNITS = {"u_texture_1": 1, "u_texture_2": 2, "u_texture_cubemap": 3}
_INCLUDE = re.compile(r'^\s*#include\s+"([^"]+)"\s*$', re.MULTILINE)


@dataclass
class ShadingSettings:
    """Uniform values, named after the reference's. `uniforms` overrides any uniform by name, last."""
    light_pos: tuple = (0.5, 2.0, 2.0)
    light_intensity: tuple = (3.0, 3.0, 3.0)
    ambient_intensity: tuple = (1.0, 1.0, 1.0)
    color: tuple = (1.0, 1.0, 1.0, 1.0)  # the cloth's surface colour
    plane_color: tuple = (0.62, 0.62, 0.6, 1.0)  # the colliders' clay: planes
    collider_color: tuple = (0.55, 0.53, 0.5, 1.0)  # spheres and meshes
    ka: float = 0.1
    kd: float = 1.0
    ks: float = 0.6
    shininess: float = 80.0
    phong_part: str = "all"  # show one Blinn-Phong term alone (phong, bump, displacement)
    normal_scaling: float = 2.0
    height_scaling: float = 0.1
    cubemap_rotation: float = 0.0  # degrees the environment is turned about +y
    springs: tuple = SPRING_KINDS  # kinds the wireframe draws
    spring_colors: dict = field(default_factory=lambda: {"structural": (0.95, 0.95, 0.95, 1.0),
                                                         "shearing": (0.30, 0.70, 1.00, 1.0),
                                                         "bending": (1.00, 0.45, 0.25, 1.0)})
    background: tuple = (0.25, 0.25, 0.25)
    uniforms: dict = field(default_factory=dict)

    def __post_init__(self):
        if self.phong_part not in PHONG_PARTS:
            raise ValueError(f"phong part {self.phong_part!r}: one of {', '.join(PHONG_PARTS)}")
        unknown = [k for k in self.springs if k not in SPRING_KINDS]
        if unknown:
            raise ValueError(f"spring kind {unknown[0]!r}: one of {', '.join(SPRING_KINDS)}")

    def lighting_coefficients(self) -> tuple:
        keep = {"all": (1, 1, 1), "ambient": (1, 0, 0), "diffuse": (0, 1, 0), "specular": (0, 0, 1)}[self.phong_part]
        return self.ka * keep[0], self.kd * keep[1], self.ks * keep[2]


def load_shader_source(name: str) -> str:
    """A GLSL file with its `#include "file"` lines replaced by the files' text (one level is enough here)."""
    text = (SHADER_DIR / name).read_text()
    return _INCLUDE.sub(lambda m: (SHADER_DIR / m.group(1)).read_text(), text)


class _Drawable:
    """Vertex buffers of one mesh and its vertex arrays, one per program, made on first use."""

    def __init__(self, ctx, mesh: geometry.Mesh, dynamic: bool = False):
        self.ctx = ctx
        self.buffers = {
            "in_position": (ctx.buffer(mesh.positions.astype("f4").tobytes(), dynamic=dynamic), "3f"),
            "in_normal": (ctx.buffer(mesh.normals.astype("f4").tobytes(), dynamic=dynamic), "3f"),
            "in_uv": (ctx.buffer(mesh.uvs.astype("f4").tobytes()), "2f"),
            "in_tangent": (ctx.buffer(mesh.tangents.astype("f4").tobytes(), dynamic=dynamic), "4f"),
        }
        self.indices = {"triangles": ctx.buffer(mesh.triangles.astype("u4").tobytes())}
        if len(mesh.lines):
            self.indices["lines"] = ctx.buffer(mesh.lines.astype("u4").tobytes())
        self._arrays = {}

    def add_lines(self, name: str, pairs: np.ndarray) -> None:
        self.indices[name] = self.ctx.buffer(np.ascontiguousarray(pairs, dtype="u4").tobytes()) if len(pairs) else None

    def write(self, name: str, data: np.ndarray) -> None:
        self.buffers[name][0].write(np.ascontiguousarray(data, dtype="f4").tobytes())

    def draw(self, program, indices: str, mode) -> None:
        key = (id(program), indices)
        if key not in self._arrays:
            if self.indices.get(indices) is None:
                return
            content = [(buf, fmt, name) for name, (buf, fmt) in self.buffers.items() if name in program]
            self._arrays[key] = self.ctx.vertex_array(program, content, self.indices[indices],
                                                      index_element_size=4)
        self._arrays[key].render(mode)

    def release(self) -> None:
        for vao in self._arrays.values():
            vao.release()
        for buf, _ in self.buffers.values():
            buf.release()
        for buf in self.indices.values():
            if buf is not None:
                buf.release()


class Renderer:
    """Renders cloth frames offscreen. Make one and draw many frames with it: the context, programs, meshes
    and textures are made once. Use it from the thread (and process) that made it."""

    def __init__(self, width: int, height: int, msaa: int = 4, ctx: moderngl.Context | None = None):
        if width < 1 or height < 1:
            raise ValueError(f"image size must be positive, got {width}x{height}")
        self.ctx = ctx or create_context()
        self.width, self.height = int(width), int(height)
        limit = self.ctx.info["GL_MAX_RENDERBUFFER_SIZE"]
        if max(width, height) > limit:
            raise ValueError(f"image size {width}x{height} exceeds this OpenGL's limit of {limit} pixels a side")
        if msaa > 1 and msaa > self.ctx.max_samples:
            raise ValueError(f"msaa {msaa} exceeds this OpenGL's maximum of {self.ctx.max_samples} samples")
        self.msaa = msaa if msaa > 1 else 0
        self._owner = (os.getpid(), threading.get_ident())
        size = (self.width, self.height)
        self._resolved = self.ctx.framebuffer(self.ctx.renderbuffer(size), self.ctx.depth_renderbuffer(size))
        self._target = self._resolved
        if self.msaa:
            self._target = self.ctx.framebuffer(self.ctx.renderbuffer(size, samples=self.msaa),
                                                self.ctx.depth_renderbuffer(size, samples=self.msaa))
        self._programs = {}
        self._cloth = None
        self._cloth_grid = None
        self._spheres, self._planes, self._meshes = [], [], []
        self._sphere_mesh = None
        self._placed = ([], [], [])
        self._textures = {}
        self.set_textures()

    # --- scene content ---------------------------------------------------------------------------------
    def set_cloth(self, num_width_points: int, num_height_points: int, triangles, uvs) -> None:
        """The cloth's fixed topology; positions and normals come with each frame."""
        n = num_width_points * num_height_points
        uvs = np.asarray(uvs, dtype=np.float32).reshape(n, 2)
        zeros = np.zeros((n, 3), dtype=np.float32)
        mesh = geometry.Mesh(zeros, zeros, uvs, np.zeros((n, 4), np.float32),
                             np.asarray(triangles, dtype=np.uint32).reshape(-1, 3), np.zeros((0, 2), np.uint32))
        if self._cloth is not None:
            self._cloth.release()
        self._cloth = _Drawable(self.ctx, mesh, dynamic=True)
        for kind in SPRING_KINDS:
            self._cloth.add_lines(kind, geometry.spring_lines(num_width_points, num_height_points, kind))
        self._cloth_grid = (num_width_points, num_height_points)

    def set_objects(self, spheres=(), planes=(), sphere_lat: int = 40, sphere_lon: int = 40, meshes=()) -> None:
        """spheres: (origin, radius) pairs; planes: (point, normal) pairs; meshes: (vertices (V, 3),
        triangles (T, 3), vertex normals (V, 3)) triples, in world space."""
        for drawable, _ in self._planes + self._meshes:
            drawable.release()
        self._meshes = [(_Drawable(self.ctx, geometry.triangle_mesh(v, t, n)), _model_matrix()) for v, t, n in meshes]
        if self._sphere_mesh is not None:
            self._sphere_mesh.release()
        self._sphere_mesh = _Drawable(self.ctx, geometry.sphere_mesh(sphere_lat, sphere_lon)) if spheres else None
        self._spheres = [_model_matrix(origin, radius * geometry.SPHERE_RENDER_SCALE) for origin, radius in spheres]
        self._planes = [(_Drawable(self.ctx, geometry.plane_mesh(point, normal)), _model_matrix())
                        for point, normal in planes]
        self._placed = (list(self._spheres), [m for _, m in self._planes], [m for _, m in self._meshes])

    def pose_objects(self, sphere_poses=(), plane_poses=(), mesh_poses=()) -> None:
        """Move the objects of set_objects rigidly (a moving collider, frame by frame): geometry.posed."""
        spheres, planes, meshes = map(geometry.posed, self._placed, (sphere_poses, plane_poses, mesh_poses))
        self._spheres = spheres
        self._planes = [(d, m) for (d, _), m in zip(self._planes, planes)]
        self._meshes = [(d, m) for (d, _), m in zip(self._meshes, meshes)]

    def set_textures(self, color=None, height=None, cube_faces=None) -> None:
        """color (H, W, 3) uint8, height (H, W) in [0, 1], cube_faces (6, N, N, 3) uint8: an array, a function
        that makes one, or None for the generated default. Each is made and uploaded when a shader first samples
        it, so a run of shaders that use none pays nothing for them."""
        for tex in self._textures.values():
            tex.release()
        self._textures = {}
        self._texture_sources = {"u_texture_1": (color, textures.fabric_texture),
                                 "u_texture_2": (height, textures.cobblestone_height),
                                 "u_texture_cubemap": (cube_faces, textures.sky_cubemap)}

    def _texture(self, name: str):
        if name not in self._textures:
            given, default = self._texture_sources[name]
            data = default() if given is None else given() if callable(given) else given
            self._textures[name] = self._upload(name, data)
        return self._textures[name]

    def _upload(self, name: str, data: np.ndarray):
        ctx = self.ctx
        if name == "u_texture_1":
            color = np.ascontiguousarray(np.asarray(data, dtype=np.uint8)[..., :3])
            tex = ctx.texture((color.shape[1], color.shape[0]), 3, color.tobytes(), alignment=1)
            tex.repeat_x = tex.repeat_y = True
            tex.build_mipmaps()
            tex.filter = (moderngl.LINEAR_MIPMAP_LINEAR, moderngl.LINEAR)
            tex.anisotropy = 8.0
        elif name == "u_texture_2":
            height = np.ascontiguousarray(np.asarray(data, dtype=np.float32))
            tex = ctx.texture((height.shape[1], height.shape[0]), 1, height.tobytes(), dtype="f4")
            tex.repeat_x = tex.repeat_y = True
            tex.filter = (moderngl.LINEAR, moderngl.LINEAR)
        else:
            faces = np.ascontiguousarray(np.asarray(data, dtype=np.uint8))
            tex = ctx.texture_cube((faces.shape[1], faces.shape[1]), 3, faces.tobytes(), alignment=1)
            tex.filter = (moderngl.LINEAR, moderngl.LINEAR)
        return tex

    # --- drawing ---------------------------------------------------------------------------------------
    def program(self, shader: str) -> moderngl.Program:
        if shader not in PROGRAMS and shader != "collider":
            raise ValueError(f"unknown shader {shader!r}: one of {', '.join(SHADERS)}")
        if shader not in self._programs:
            vert, frag = PROGRAMS.get(shader, COLLIDER_PROGRAM)
            self._programs[shader] = self.ctx.program(vertex_shader=load_shader_source(vert),
                                                      fragment_shader=load_shader_source(frag))
        return self._programs[shader]

    def update_cloth(self, positions, normals) -> None:
        """Upload one frame's cloth; draw() it with as many shaders as wanted."""
        if self._cloth is None:
            raise RuntimeError("set_cloth() first: the renderer has no cloth topology")
        nw, nh = self._cloth_grid
        positions = np.asarray(positions, dtype=np.float32).reshape(nw * nh, 3)
        normals = np.asarray(normals, dtype=np.float32).reshape(nw * nh, 3)
        self._cloth.write("in_position", positions)
        self._cloth.write("in_normal", normals)
        self._cloth.write("in_tangent", geometry.cloth_tangents(positions, normals, nw, nh))

    def render(self, positions, normals, shader: str, camera: Camera, settings: ShadingSettings | None = None):
        self.update_cloth(positions, normals)
        return self.draw(shader, camera, settings)

    def draw(self, shader: str, camera: Camera, settings: ShadingSettings | None = None) -> np.ndarray:
        """The current cloth and objects through one shader: an (H, W, 3) uint8 image, row 0 at the top."""
        self._check_owner()
        settings = settings or ShadingSettings()
        program = self.program(shader)
        self._set_uniforms(program, shader, camera, settings)
        ctx = self.ctx
        self._target.use()
        ctx.enable(moderngl.DEPTH_TEST)
        ctx.disable(moderngl.CULL_FACE)
        self._target.clear(*settings.background, 1.0, depth=1.0)
        for name, unit in TEXTURE_UNITS.items():
            if name in program:
                self._texture(name).use(location=unit)
        identity = _model_matrix()
        if shader == "wireframe":
            self._set(program, "u_model", _matrix(identity))
            for kind in settings.springs:
                self._set(program, "u_color", settings.spring_colors[kind])
                self._cloth.draw(program, kind, moderngl.LINES)
        else:
            self._set(program, "u_model", _matrix(identity))
            self._set(program, "u_color", settings.color)
            self._cloth.draw(program, "triangles", moderngl.TRIANGLES)
        self._draw_colliders(camera, settings)
        if self.msaa:
            ctx.copy_framebuffer(self._resolved, self._target)
        data = self._resolved.read(components=3, alignment=1)
        return np.frombuffer(data, dtype=np.uint8).reshape(self.height, self.width, 3)[::-1].copy()

    def _draw_colliders(self, camera: Camera, settings: ShadingSettings) -> None:
        """Spheres, planes and meshes in the colliders' own material (COLLIDER_PROGRAM), whatever the cloth's."""
        if not (self._spheres or self._planes or self._meshes):
            return
        program = self.program("collider")
        self._set_uniforms(program, "collider", camera, settings)
        self._set(program, "u_color", settings.collider_color)
        for model in self._spheres:
            self._set(program, "u_model", _matrix(model))
            self._sphere_mesh.draw(program, "triangles", moderngl.TRIANGLES)
        for drawable, model in self._meshes:
            self._set(program, "u_model", _matrix(model))
            drawable.draw(program, "triangles", moderngl.TRIANGLES)
        self._set(program, "u_color", settings.plane_color)
        for drawable, model in self._planes:
            self._set(program, "u_model", _matrix(model))
            drawable.draw(program, "triangles", moderngl.TRIANGLES)

    def _set_uniforms(self, program, shader, camera: Camera, settings: ShadingSettings) -> None:
        ka, kd, ks = settings.lighting_coefficients()
        values = {
            "u_view_projection": _matrix(camera.view_projection(self.width / self.height)),
            "u_cam_pos": tuple(camera.position()),
            "u_light_pos": settings.light_pos, "u_light_intensity": settings.light_intensity,
            "u_ambient_intensity": settings.ambient_intensity,
            "u_ka": ka, "u_kd": kd if shader != "diffuse" else settings.kd, "u_ks": ks,
            "u_shininess": settings.shininess,
            "u_normal_scaling": settings.normal_scaling, "u_height_scaling": settings.height_scaling,
            "u_cubemap_rotation": _matrix(textures.rotation_about_y(-settings.cubemap_rotation)),
            **TEXTURE_UNITS,
        }
        if "u_texture_2_size" in program:  # texels of the height map, for its finite differences
            values["u_texture_2_size"] = tuple(float(v) for v in self._texture("u_texture_2").size)
        for name, value in values.items():
            self._set(program, name, value)
        for name, value in settings.uniforms.items():
            self._set(program, name, value)

    @staticmethod
    def _set(program, name: str, value) -> None:
        if name not in program:
            return  # this shader does not use it (or the compiler dropped it)
        uniform = program[name]
        if isinstance(value, bytes):
            uniform.write(value)
        elif isinstance(value, (tuple, list, np.ndarray)) and uniform.dimension == 1:
            uniform.value = float(value[0]) if uniform.gl_type == moderngl.FLOAT else int(value[0])
        else:
            uniform.value = tuple(float(v) for v in value) if isinstance(value, (tuple, list, np.ndarray)) else value

    def uniform_sizes(self, shader: str) -> dict:
        """The shader's active uniforms: name -> number of components (a mat4 has 16)."""
        program = self.program(shader)
        return {name: program[name].dimension for name in program if isinstance(program[name], moderngl.Uniform)}

    def _check_owner(self) -> None:
        if (os.getpid(), threading.get_ident()) != self._owner:
            raise RuntimeError("a Renderer's OpenGL context belongs to the thread and process that made it; "
                               "make a new Renderer here (no fork or thread hand-over after a context exists)")

    def release(self) -> None:
        for drawable in [self._cloth, self._sphere_mesh] + [d for d, _ in self._planes + self._meshes]:
            if drawable is not None:
                drawable.release()
        for obj in list(self._programs.values()) + list(self._textures.values()):
            obj.release()
        self._programs, self._textures = {}, {}
