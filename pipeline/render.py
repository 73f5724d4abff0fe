"""Stage 3: `clothsim render` re-shades logged frames headlessly (moderngl through EGL): PNGs, a video, a sheet.

Reads the log through schemas.log and hands arrays to render/; the solver never runs here."""
from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

from pipeline.errors import EXIT_FAILURE, UserError
from pipeline.logs import open_log_for
from pipeline.progress import progress
from render import textures
from render.camera import DEFAULT_FOV_Y, VIEWS, fit_to_bounds, reference_camera
from render.context import RenderContextError
from render.renderer import PHONG_PARTS, SHADERS, SPRING_KINDS, Renderer, ShadingSettings
from render.video import VIDEO_SUFFIXES, VideoWriter

DEFAULT_SIZE = "800x600"
DEFAULT_OUT = Path("out/renders")
MAX_SIDE = 8192
COLOR_TEXTURES = {"fabric": textures.fabric_texture, "checker": textures.checker_texture}
HEIGHT_MAPS = {"cobblestone": textures.cobblestone_height, "brick": textures.brick_height}


def register(sub, help_line: str) -> None:
    p = sub.add_parser(
        "render", help=help_line,
        description="Render logged cloth frames offscreen with the reference's GLSL shaders (Mesa llvmpipe "
                    "through EGL when there is no GPU). The solver never runs: change a shader, re-render.")
    p.add_argument("log", type=Path, help="an MCAP log written by `clothsim simulate`")
    p.add_argument("--shader", default="phong", metavar="NAME",
                   help=f"one of {', '.join(SHADERS)}; several separated by commas, or all (default phong)")
    p.add_argument("--frames", metavar="A:B:STEP",
                   help="frames as a Python slice (B excluded), e.g. 0:75:5, 40: or one frame 74 (default all)")
    p.add_argument("--size", default=DEFAULT_SIZE, metavar="WxH", help=f"image size (default {DEFAULT_SIZE})")
    p.add_argument("--msaa", type=int, default=4, metavar="N", help="samples per pixel, 0 for none (default 4)")
    p.add_argument("--out", type=Path, metavar="DIR",
                   help="where the PNGs go (default out/renders/LOG_STEM/SHADER/; with several shaders "
                        "DIR/SHADER/)")
    p.add_argument("--video", type=Path, metavar="OUT.mp4|OUT.gif",
                   help="also write a video (with several shaders, one per shader: OUT_SHADER.mp4)")
    p.add_argument("--fps", type=float, help="video frame rate (default: the log's rate over the frame step)")
    p.add_argument("--sheet", action="store_true",
                   help="also write sheet.png: a labelled grid of SHEET_FRAMES frames by shader")
    p.add_argument("--sheet-frames", type=int, default=4, metavar="N",
                   help="frames on the sheet, evenly picked from --frames (default 4)")
    p.add_argument("--no-png", action="store_true", help="write no per-frame PNGs (only the video or sheet)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")

    camera = p.add_argument_group("camera (default: the reference's, aimed at the first rendered frame)")
    camera.add_argument("--view", default="front", metavar="NAME", help=f"preset: {', '.join(VIEWS)}")
    camera.add_argument("--camera-theta", type=float, metavar="DEG", help="azimuth about +y, from +z towards +x")
    camera.add_argument("--camera-phi", type=float, metavar="DEG", help="angle from +y (90 = level)")
    camera.add_argument("--camera-distance", type=float, metavar="M",
                        help="distance from the target (default 1.8 per metre of cloth)")
    camera.add_argument("--camera-target", metavar="X,Y,Z",
                        help="look at this point (default: the cloth's mean position with y halved)")
    camera.add_argument("--fit", action="store_true",
                        help="aim at and frame the cloth (and spheres) over all the rendered frames instead")
    camera.add_argument("--fov", type=float, default=DEFAULT_FOV_Y, metavar="DEG",
                        help=f"vertical field of view (default {DEFAULT_FOV_Y:g})")

    look = p.add_argument_group("shading (uniform defaults are the reference's)")
    look.add_argument("--springs", metavar="KINDS",
                      help=f"wireframe: spring kinds to draw, from {', '.join(SPRING_KINDS)} "
                           "(default: the kinds the log's solver enabled)")
    look.add_argument("--phong-part", default="all", metavar="PART",
                      help=f"show one Blinn-Phong term: {', '.join(PHONG_PARTS)} (default all)")
    look.add_argument("--light-pos", metavar="X,Y,Z", help="u_light_pos (default 0.5,2,2)")
    look.add_argument("--light-intensity", metavar="R,G,B", help="u_light_intensity (default 3,3,3)")
    look.add_argument("--color", metavar="R,G,B", help="u_color of the cloth and spheres (default 1,1,1)")
    look.add_argument("--ka", type=float, default=0.1, help="ambient coefficient (default 0.1)")
    look.add_argument("--kd", type=float, default=1.0, help="diffuse coefficient (default 1.0)")
    look.add_argument("--ks", type=float, default=0.6, help="specular coefficient (default 0.6)")
    look.add_argument("--shininess", type=float, default=80.0, help="specular exponent p (default 80)")
    look.add_argument("--normal-scaling", type=float, default=2.0, help="u_normal_scaling k_n (default 2)")
    look.add_argument("--height-scaling", type=float, default=0.1, help="u_height_scaling k_h (default 0.1)")
    look.add_argument("--background", metavar="R,G,B", help="clear colour (default 0.25,0.25,0.25)")
    look.add_argument("--uniform", action="append", default=[], metavar="NAME=V[,V...]",
                      help="set any uniform by name, last, e.g. --uniform u_shininess=20")
    look.add_argument("--sphere-lat", type=int, default=40, metavar="N", help="sphere latitude bands (default 40)")
    look.add_argument("--sphere-lon", type=int, default=40, metavar="N", help="sphere longitude bands (default 40)")

    assets = p.add_argument_group("textures (generated unless a file is given)")
    assets.add_argument("--texture", default="fabric", metavar="fabric|checker|IMAGE",
                        help="colour texture u_texture_1")
    assets.add_argument("--height-map", default="cobblestone", metavar="cobblestone|brick|IMAGE",
                        help="height map u_texture_2 for bump and displacement")
    assets.add_argument("--cubemap", default="sky", metavar="sky|DIR|SIX,IMAGES",
                        help="environment for mirror: generated sky, a folder with posx..negz images, "
                             "or six comma-separated images in the order +x,-x,+y,-y,+z,-z")
    assets.add_argument("--cubemap-rotation", type=float, default=0.0, metavar="DEG",
                        help="turn the environment about +y")
    p.set_defaults(func=run)


# --- argument parsing ---------------------------------------------------------------------------------------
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


# --- the command --------------------------------------------------------------------------------------------
def _read_frame(log, index: int):
    """A frame, or the exception that kept it from being read (a torn or corrupt log): rendering stops there."""
    try:
        return log.frame(index)
    except Exception as exc:  # LogError, a protobuf decode error or wrongly sized arrays: all mean unreadable
        return exc


def _bounds(log, frames: range, first) -> tuple:
    """The box holding the cloth over the readable rendered frames, and the scene's spheres."""
    lower, upper = first.positions.min(axis=0), first.positions.max(axis=0)
    for index in frames[1:]:
        frame = _read_frame(log, index)
        if isinstance(frame, Exception):
            break
        lower, upper = np.minimum(lower, frame.positions.min(axis=0)), np.maximum(upper, frame.positions.max(axis=0))
    for sphere in log.scene.get("sphere", []):
        origin, radius = np.asarray(sphere["origin"], dtype=np.float64), float(sphere["radius"])
        lower, upper = np.minimum(lower, origin - radius), np.maximum(upper, origin + radius)
    return lower, upper


def _sheet_picks(frames: range, count: int) -> list:
    if count < 1:
        raise UserError(f"--sheet-frames: must be at least 1, got {count}")
    if len(frames) <= count:
        return list(frames)
    return [frames[round(i * (len(frames) - 1) / (count - 1))] for i in range(count)] if count > 1 else [frames[0]]


def _output_dirs(args, shaders) -> tuple[Path, dict]:
    root = args.out if args.out is not None else DEFAULT_OUT / args.log.stem
    if len(shaders) == 1:
        frame_dir = args.out if args.out is not None else root / shaders[0]
        return frame_dir, {shaders[0]: frame_dir}
    return root, {s: root / s for s in shaders}


def _video_paths(path: Path | None, shaders) -> dict:
    if path is None:
        return {}
    if path.suffix.lower() not in VIDEO_SUFFIXES:
        raise UserError(f"--video {path}: the file must end in {' or '.join(VIDEO_SUFFIXES)}")
    if len(shaders) == 1:
        return {shaders[0]: path}
    return {s: path.with_name(f"{path.stem}_{s}{path.suffix}") for s in shaders}


def run(args) -> int:
    shaders = parse_choice_list(args.shader, "--shader", SHADERS)
    width, height = parse_size(args.size)
    if args.msaa < 0:
        raise UserError(f"--msaa: must be 0 (off) or a sample count, got {args.msaa}")
    if args.view not in VIEWS:
        raise UserError(f"--view: unknown view {args.view!r}; choose from {', '.join(VIEWS)}")
    if args.fps is not None and not args.fps > 0:
        raise UserError(f"--fps: must be positive, got {args.fps}")
    target = parse_vector(args.camera_target, "--camera-target")
    log = open_log_for("render", args.log)
    frames = parse_frames(args.frames, log.frame_count, args.log)
    settings = build_settings(args, log)
    sheet_picks = set(_sheet_picks(frames, args.sheet_frames)) if args.sheet else set()
    root, frame_dirs = _output_dirs(args, shaders)
    video_paths = _video_paths(args.video, shaders)
    assets = load_assets(args)

    first = _read_frame(log, frames[0])
    if isinstance(first, Exception):
        raise UserError(f"{args.log}: frame {frames[0]} is unreadable ({first})") from None
    cloth = log.scene.get("cloth", {})
    camera = reference_camera(first.positions, float(max(cloth.get("width", 1.0), cloth.get("height", 1.0))),
                              view=args.view, theta=args.camera_theta, phi=args.camera_phi,
                              distance=args.camera_distance, fov_y=args.fov)
    if args.fit:
        camera = fit_to_bounds(camera, *_bounds(log, frames, first), aspect=width / height)
    if target is not None:
        camera.target = target

    try:
        renderer = Renderer(width, height, msaa=args.msaa)
    except RenderContextError as exc:
        raise UserError(str(exc), code=EXIT_FAILURE) from None
    except ValueError as exc:
        raise UserError(f"--size/--msaa: {exc}") from None
    try:
        renderer.set_cloth(log.topology.num_width_points, log.topology.num_height_points,
                           log.topology.triangles, log.topology.uvs)
        renderer.set_objects([(s["origin"], s["radius"]) for s in log.scene.get("sphere", [])],
                             [(p["point"], p["normal"]) for p in log.scene.get("plane", [])],
                             sphere_lat=args.sphere_lat, sphere_lon=args.sphere_lon)
    except ValueError as exc:
        raise UserError(f"--sphere-lat/--sphere-lon: {exc}") from None
    renderer.set_textures(**assets)
    check_uniforms(settings.uniforms, [renderer.uniform_sizes(s) for s in shaders])

    if not args.no_png:
        for d in frame_dirs.values():
            try:
                d.mkdir(parents=True, exist_ok=True)
            except OSError as exc:
                raise UserError(f"{d}: cannot create: {exc.strerror or exc}", code=EXIT_FAILURE) from None
    fps = args.fps or log.frames_per_sec / frames.step
    videos = {s: VideoWriter(p, fps) for s, p in video_paths.items()}
    for p in video_paths.values():
        p.parent.mkdir(parents=True, exist_ok=True)
    tiles, rendered, unreadable = [], [], None
    started = time.perf_counter()
    try:
        with progress(total=len(frames) * len(shaders), desc=f"render {args.log.stem}", unit="image",
                      disable=args.quiet) as bar:
            for index in frames:
                frame = first if index == frames[0] else _read_frame(log, index)
                if isinstance(frame, Exception):
                    unreadable = (index, frame)
                    break
                renderer.update_cloth(frame.positions, frame.normals)
                for shader in shaders:
                    image = renderer.draw(shader, camera, settings)
                    if not args.no_png:
                        _save_png(image, frame_dirs[shader] / f"frame_{index:05d}.png")
                    if shader in videos:
                        videos[shader].append(image)
                    if index in sheet_picks:
                        tiles.append((index, frame.sim_time, shader, image))
                    bar.update(1)
                rendered.append(index)
    finally:
        for video in videos.values():
            video.close()
        renderer.release()
    wall = time.perf_counter() - started

    if unreadable is not None:
        index, exc = unreadable
        print(f"clothsim render: warning: {args.log}: frames from {index} on are unreadable ({exc}); "
              f"rendered the {len(rendered)} readable frames before it", file=sys.stderr)
    outputs = []
    if not args.no_png:
        names = f"frame_{rendered[0]:05d}.png" if len(rendered) == 1 else \
            f"frame_{rendered[0]:05d}..{rendered[-1]:05d}.png ({len(rendered)} files)"
        outputs.append(f"{root}/" + (f"{{{','.join(shaders)}}}/" if len(shaders) > 1 else "") + names)
    outputs += [str(p) for p in video_paths.values()]
    if args.sheet and tiles:
        sheet_path = root / "sheet.png"
        _write_sheet(tiles, shaders, sheet_path)
        outputs.append(str(sheet_path))
    images = len(rendered) * len(shaders)
    print(f"rendered {len(rendered)} frames x {len(shaders)} shader{'s' if len(shaders) > 1 else ''} at "
          f"{width}x{height} (msaa {renderer.msaa}) in {wall:.1f} s ({images / wall if wall else 0:.1f} images/s)"
          f" -> {', '.join(outputs) if outputs else 'nothing written (--no-png)'}")
    return 0


def _save_png(image: np.ndarray, path: Path) -> None:
    from PIL import Image
    try:
        Image.fromarray(image).save(path, compress_level=3)
    except OSError as exc:
        raise UserError(f"{path}: cannot write: {exc.strerror or exc}", code=EXIT_FAILURE) from None


def _write_sheet(tiles, shaders, path: Path) -> None:
    from render.sheet import contact_sheet
    tiles = sorted(tiles, key=lambda t: (t[0], shaders.index(t[2])))  # rows by frame, columns by shader
    labels = [f"{shader}  frame {index}  {sim_time:.2f} s" for index, sim_time, shader, _ in tiles]
    one_frame = len(tiles) == len(shaders)
    # several frames: a row per frame, a column per shader; one frame: wrap the shaders four to a row
    columns = len(shaders) if len(shaders) > 1 and not one_frame else min(4, len(tiles))
    path.parent.mkdir(parents=True, exist_ok=True)
    contact_sheet([t[3] for t in tiles], labels, columns).save(path)
