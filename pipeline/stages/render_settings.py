"""From the render options (render_options.py) to what the renderer takes: sizes, frames, shading, textures,
camera and output paths, each checked with a one-line error naming the option."""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from pipeline.errors import UserError
from render import textures
from render.camera import DEFAULT_FOV_Y, VIEWS
from render.renderer import PHONG_PARTS, SHADERS, SPRING_KINDS, ShadingSettings
from render.video import VIDEO_SUFFIXES

DEFAULT_OUT = Path("out/renders")
MAX_SIDE = 8192
COLOR_TEXTURES = {"fabric": textures.fabric_texture, "checker": textures.checker_texture}
HEIGHT_MAPS = {"cobblestone": textures.cobblestone_height, "brick": textures.brick_height}


@dataclass
class CameraSpec:
    """The camera as asked for; the renderer's camera is made from it and the first rendered frame."""
    view: str = "front"
    theta: float | None = None
    phi: float | None = None
    distance: float | None = None
    target: tuple | None = None
    fit: bool = False
    fov: float = DEFAULT_FOV_Y


@dataclass
class RenderSettings:
    """Everything render_frames needs besides the log."""
    shaders: tuple
    frames: range
    width: int
    height: int
    msaa: int
    camera: CameraSpec
    shading: ShadingSettings
    assets: dict  # color, height, cube_faces: arrays, or the functions that make the built-in ones
    sphere_lat: int = 40
    sphere_lon: int = 40


@dataclass
class RenderOutputs:
    """Where render_log writes: PNG folders per shader (none with --no-png), videos, the sheet."""
    root: Path
    frame_dirs: dict = field(default_factory=dict)  # shader -> folder, empty for no PNGs
    videos: dict = field(default_factory=dict)  # shader -> path
    fps: float = 30.0
    sheet: Path | None = None
    sheet_picks: set = field(default_factory=set)


def parse_size(text: str) -> tuple[int, int]:
    parts = text.lower().split("x")
    try:
        width, height = (int(v) for v in parts)
    except ValueError:
        raise UserError(f"--size: expected WIDTHxHEIGHT such as 1024x800, got {text!r}") from None
    if not (1 <= width <= MAX_SIDE and 1 <= height <= MAX_SIDE):
        raise UserError(f"--size: each side must be 1..{MAX_SIDE} pixels, got {text!r}")
    return width, height


def parse_frames(text: str | None, frame_count: int, log_path: Path) -> range:
    if frame_count == 0:
        raise UserError(f"{log_path}: the log holds no frames")
    last = frame_count - 1
    if text is None:
        return range(frame_count)
    parts = text.split(":")
    try:
        if len(parts) == 1:
            start = int(parts[0])
            stop, step = start + 1, 1
        elif len(parts) in (2, 3):
            start = int(parts[0]) if parts[0] else 0
            stop = int(parts[1]) if parts[1] else frame_count
            step = int(parts[2]) if len(parts) == 3 and parts[2] else 1
        else:
            raise ValueError
    except ValueError:
        raise UserError(f"--frames: expected A, A:B or A:B:STEP with whole numbers, got {text!r}") from None
    if step < 1:
        raise UserError(f"--frames: the step must be at least 1, got {step}")
    if start < 0:  # negatives count from the end, as in Python: -1 is the last frame
        start += frame_count
        stop = start + 1 if len(parts) == 1 else stop
    if stop < 0:
        stop += frame_count
    if not 0 <= start <= last:
        raise UserError(f"--frames {text}: frame {start} is outside the log ({log_path} has frames 0..{last})")
    if not start < stop <= frame_count:
        raise UserError(f"--frames {text}: the end {stop} must be after {start} and at most {frame_count} "
                        f"({log_path} has frames 0..{last}; the end is excluded)")
    return range(start, stop, step)


def parse_vector(text: str | None, option: str, sizes=(3,)):
    if text is None:
        return None
    try:
        values = tuple(float(v) for v in text.split(","))
    except ValueError:
        raise UserError(f"{option}: expected {' or '.join(map(str, sizes))} comma-separated numbers, "
                        f"got {text!r}") from None
    if len(values) not in sizes or not all(np.isfinite(values)):
        raise UserError(f"{option}: expected {' or '.join(map(str, sizes))} finite comma-separated numbers, "
                        f"got {text!r}")
    return values


def parse_choice_list(text: str, option: str, choices, allow_all: bool = True) -> tuple:
    names = [n.strip() for n in text.split(",") if n.strip()]
    if allow_all and names == ["all"]:
        return tuple(choices)
    unknown = [n for n in names if n not in choices]
    if unknown or not names:
        what = f"unknown {option.strip('-')} {unknown[0]!r}" if unknown else "empty list"
        raise UserError(f"{option}: {what}; choose from {', '.join(choices)}{' or all' if allow_all else ''}")
    return tuple(dict.fromkeys(names))


def parse_uniforms(items) -> dict:
    uniforms = {}
    for item in items:
        name, sep, value = item.partition("=")
        if not sep or not name.startswith("u_"):
            raise UserError(f"--uniform: expected NAME=VALUE with a u_ name, got {item!r}")
        uniforms[name] = parse_vector(value, f"--uniform {name}", sizes=(1, 2, 3, 4))
    return uniforms


def check_uniforms(uniforms: dict, shader_uniforms: list) -> None:
    """Every --uniform must exist in a selected shader, with as many components as it has there."""
    for name, value in uniforms.items():
        sizes = {sizes[name] for sizes in shader_uniforms if name in sizes}
        if not sizes:
            known = sorted(set().union(*shader_uniforms))
            raise UserError(f"--uniform {name}: no selected shader has that uniform; they have {', '.join(known)}")
        if len(value) not in sizes:
            raise UserError(f"--uniform {name}: takes {' or '.join(map(str, sorted(sizes)))} numbers, "
                            f"got {len(value)}")


def spring_kinds(args, log) -> tuple:
    if args.springs is not None:
        return parse_choice_list(args.springs, "--springs", SPRING_KINDS, allow_all=True)
    enabled = log.solver.get("enabled_springs")
    if enabled is None:
        cloth = log.scene.get("cloth", {})
        enabled = [k for k in SPRING_KINDS if cloth.get(f"enable_{k}", True)]
    return tuple(k for k in SPRING_KINDS if k in enabled)


def build_settings(args, log) -> ShadingSettings:
    if args.phong_part not in PHONG_PARTS:
        raise UserError(f"--phong-part: unknown part {args.phong_part!r}; choose from {', '.join(PHONG_PARTS)}")
    optional = {
        "light_pos": parse_vector(args.light_pos, "--light-pos"),
        "light_intensity": parse_vector(args.light_intensity, "--light-intensity"),
        "color": parse_vector(args.color, "--color", sizes=(3, 4)),
        "background": parse_vector(args.background, "--background"),
    }
    if optional["color"] is not None and len(optional["color"]) == 3:
        optional["color"] = optional["color"] + (1.0,)
    return ShadingSettings(ka=args.ka, kd=args.kd, ks=args.ks, shininess=args.shininess,
                           phong_part=args.phong_part, normal_scaling=args.normal_scaling,
                           height_scaling=args.height_scaling, cubemap_rotation=args.cubemap_rotation,
                           springs=spring_kinds(args, log), uniforms=parse_uniforms(args.uniform),
                           **{k: v for k, v in optional.items() if v is not None})


def load_assets(args) -> dict:
    """The textures the options name: files are read now, so a bad one is reported before any rendering; the
    built-in ones are passed as the functions that make them, made only if a shader samples them."""
    try:
        color = COLOR_TEXTURES[args.texture] if args.texture in COLOR_TEXTURES else \
            textures.load_color_image(args.texture)
        height = HEIGHT_MAPS[args.height_map] if args.height_map in HEIGHT_MAPS else \
            textures.load_height_map(args.height_map)
        if args.cubemap == "sky":
            cube = textures.sky_cubemap
        elif "," in args.cubemap:
            cube = textures.load_cube_faces(args.cubemap.split(","))
        else:
            cube = textures.load_cube_faces(args.cubemap)
    except textures.TextureError as exc:
        raise UserError(str(exc)) from None
    return {"color": color, "height": height, "cube_faces": cube}


def check_options(options) -> tuple:
    """The checks that need no log, so a bad option is reported before the log is opened. Returns the shaders
    and the (width, height)."""
    shaders = parse_choice_list(options.shader, "--shader", SHADERS)
    size = parse_size(options.size)
    if options.msaa < 0:
        raise UserError(f"--msaa: must be 0 (off) or a sample count, got {options.msaa}")
    if options.view not in VIEWS:
        raise UserError(f"--view: unknown view {options.view!r}; choose from {', '.join(VIEWS)}")
    if options.fps is not None and not options.fps > 0:
        raise UserError(f"--fps: must be positive, got {options.fps}")
    return shaders, size


def resolve_settings(options, log) -> RenderSettings:
    shaders, (width, height) = check_options(options)
    camera = CameraSpec(view=options.view, theta=options.camera_theta, phi=options.camera_phi,
                        distance=options.camera_distance,
                        target=parse_vector(options.camera_target, "--camera-target"), fit=options.fit,
                        fov=options.fov)
    frames = parse_frames(options.frames, log.frame_count, log.path)
    shading = build_settings(options, log)
    return RenderSettings(shaders=shaders, frames=frames, width=width, height=height, msaa=options.msaa,
                          camera=camera, shading=shading, assets=load_assets(options),
                          sphere_lat=options.sphere_lat, sphere_lon=options.sphere_lon)


def resolve_outputs(options, log, settings: RenderSettings) -> RenderOutputs:
    shaders = settings.shaders
    root = options.out if options.out is not None else DEFAULT_OUT / Path(log.path).stem
    if len(shaders) == 1:  # one shader: its folder is the root, and the sheet goes in it
        root = options.out if options.out is not None else root / shaders[0]
        frame_dirs = {shaders[0]: root}
    else:
        frame_dirs = {s: root / s for s in shaders}
    picks = set(sheet_picks(settings.frames, options.sheet_frames)) if options.sheet else set()
    return RenderOutputs(root=root, frame_dirs={} if options.no_png else frame_dirs,
                         videos=video_paths(options.video, shaders),
                         fps=options.fps or log.frames_per_sec / settings.frames.step,
                         sheet=root / "sheet.png" if options.sheet else None, sheet_picks=picks)


def sheet_picks(frames: range, count: int) -> list:
    if count < 1:
        raise UserError(f"--sheet-frames: must be at least 1, got {count}")
    if len(frames) <= count:
        return list(frames)
    return [frames[round(i * (len(frames) - 1) / (count - 1))] for i in range(count)] if count > 1 else [frames[0]]


def video_paths(path: Path | None, shaders) -> dict:
    if path is None:
        return {}
    if path.suffix.lower() not in VIDEO_SUFFIXES:
        raise UserError(f"--video {path}: the file must end in {' or '.join(VIDEO_SUFFIXES)}")
    if len(shaders) == 1:
        return {shaders[0]: path}
    return {s: path.with_name(f"{path.stem}_{s}{path.suffix}") for s in shaders}
