"""The render stage's options, as `clothsim render` takes them and as a sweep passes them for its tiles
(`render_args`, `render.OPTION` keys): one table of argparse options, so both read the same names, defaults
and checks. `resolve_settings` (render_settings.py) turns the parsed options into what the renderer takes."""
from __future__ import annotations

import argparse
import functools
from pathlib import Path

from pipeline.errors import UserError
from render.camera import DEFAULT_FOV_Y, VIEWS
from render.renderer import PHONG_PARTS, SHADERS, SPRING_KINDS

DEFAULT_SIZE = "800x600"
# bump and displacement as in the write-up's images: at the reference's 2 and 0.1, bump is hard to tell from phong
# (0.12 of a grey level apart on average on pinned2's frame 30), and 0.1 m displacement swells a 1 m cloth
NORMAL_SCALING, HEIGHT_SCALING = 100.0, 0.03


def add_render_arguments(p: argparse.ArgumentParser) -> None:
    """Every option of `clothsim render` but the log itself."""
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

    look = p.add_argument_group("shading (uniform defaults are the reference's, but for bump and displacement's "
                                "scalings: the write-up's, whose images all use 100 and 0.03)")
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
    look.add_argument("--normal-scaling", type=float, default=NORMAL_SCALING,
                      help=f"u_normal_scaling k_n of bump (default {NORMAL_SCALING:g}; the reference's is 2)")
    look.add_argument("--height-scaling", type=float, default=HEIGHT_SCALING,
                      help=f"u_height_scaling k_h of bump and displacement (default {HEIGHT_SCALING:g}; the "
                           "reference's is 0.1)")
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


class _Parser(argparse.ArgumentParser):
    def error(self, message):
        raise UserError(f"render options: {message}")


@functools.cache
def render_parser() -> argparse.ArgumentParser:
    """Built once a process (argparse takes some 50 ms the first time)."""
    parser = _Parser(prog="render", add_help=False)
    add_render_arguments(parser)
    return parser


def parse_render_args(argv: list) -> argparse.Namespace:
    """A sweep's tile options (`--shader normal --camera-phi 60 ...`) as `clothsim render` would read them;
    a bad one is a UserError."""
    return render_parser().parse_args(list(argv))
