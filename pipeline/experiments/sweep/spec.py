"""What a sweep is: a base scene, the keys it varies and their values, the frame and the look of each tile.

A preset file in `sweeps/` (run by name: `clothsim sweep writeup-sphere-ks`) is a JSON object:

    {
      "description": "one line for --help and the sheet's title",
      "scene": "sphere",                      # built-in scene name or a scene .json path
      "set": {"cloth.num_width_points": 32},  # fixed scene overrides (same keys as simulate --set)
      "vary": [                               # the sweep: every combination, in this order
        {"key": "cloth.ks", "values": [500, 5000, 50000]},
        {"key": "cloth.density", "values": [10, 1000], "labels": ["1 g/cm2", "100 g/cm2"]},
        {"key": ["render.sphere_lat", "render.sphere_lon"], "values": [16, 128], "name": "coarseness"}
      ],
      "frame": 90,                            # the frame each tile shows and the table measures
      "frames": 91,                           # frames to simulate (default frame + 1)
      "shader": "normal", "view": "front", "size": "320x240",
      "render_args": ["--height-scaling", "0.03"]   # more `clothsim render` options, for every tile
    }

`vary` may also be the shorthand {"cloth.ks": [500, 5000]}. A key is a scene key path (`cloth.ks`,
`simulation.simulation_steps`) or `render.OPTION`, a `clothsim render` option (`render.shader`,
`render.sphere_lat`): render keys change the tile but not the simulation, so variants differing only there
share one log. A list of keys sets them all to each value. `labels` replace the values on the sheet only;
`name` is the column heading in the table and on the sheet (default: the first key's last part).
"""
from __future__ import annotations

import itertools
import json
from dataclasses import dataclass, field
from pathlib import Path

from pipeline.errors import UserError

PRESETS = Path(__file__).resolve().parents[3] / "sweeps"
RENDER_PREFIX = "render."
CACHE_FORMAT = "clothsim-sweep-1"  # bump when what a log holds for the same scene changes
DEFAULT_FRAME = 90
DEFAULT_SHADER = "normal"
DEFAULT_VIEW = "front"
DEFAULT_SIZE = "320x240"
PRESET_FIELDS = {"description", "scene", "set", "vary", "frame", "frames", "shader", "view", "size",
                 "render_args"}


@dataclass
class Axis:
    """One varied quantity: the keys it sets, its values, how the sheet shows them."""
    keys: list
    values: list
    labels: list
    name: str

    @property
    def is_render(self) -> bool:
        return all(k.startswith(RENDER_PREFIX) for k in self.keys)


@dataclass
class Sweep:
    name: str
    scene: str
    fixed: list  # `--set`-style override strings
    axes: list
    frame: int
    frames: int
    shader: str
    view: str
    size: str
    render_args: list
    description: str = ""


@dataclass
class Variant:
    index: int
    values: dict  # axis name -> value
    labels: dict  # axis name -> text for the sheet
    overrides: list  # scene overrides: the sweep's fixed ones, then this variant's
    render_args: list  # `clothsim render` options after the sweep's own
    scene: dict | None = None  # normalised, every default filled; None if it does not load
    error: str = ""
    log_name: str = ""
    tile_name: str = ""
    result: dict = field(default_factory=dict)


# --- reading a sweep ---------------------------------------------------------------------------------------

def split_values(text: str) -> list:
    """`500,5000,[1,2]` -> [500, 5000, [1, 2]]: commas inside brackets or quotes belong to the value."""
    parts, depth, quote, start = [], 0, False, 0
    for i, ch in enumerate(text):
        if ch == '"':
            quote = not quote
        elif not quote and ch in "[{":
            depth += 1
        elif not quote and ch in "]}":
            depth -= 1
        elif not quote and depth == 0 and ch == ",":
            parts.append(text[start:i])
            start = i + 1
    parts.append(text[start:])
    values = []
    for raw in (p.strip() for p in parts):
        if not raw:
            continue
        try:
            values.append(json.loads(raw))
        except json.JSONDecodeError:
            values.append(raw)
    return values


def parse_vary(text: str) -> Axis:
    """`cloth.ks=500,5000` or `render.sphere_lat,render.sphere_lon=16,128`."""
    keys_text, sep, values_text = text.partition("=")
    keys = [k.strip() for k in keys_text.split(",") if k.strip()]
    if not sep or not keys or not all(all(keys_part for keys_part in k.split(".")) for k in keys):
        raise UserError(f"--vary {text}: expected KEY[,KEY...]=VALUE,VALUE,... such as cloth.ks=500,5000")
    values = split_values(values_text)
    if not values:
        raise UserError(f"--vary {text}: no values")
    return make_axis(keys, values, None, None, f"--vary {text}")


def make_axis(keys, values, labels, name, origin: str) -> Axis:
    keys = [keys] if isinstance(keys, str) else list(keys)
    if not keys or not all(isinstance(k, str) and k for k in keys):
        raise UserError(f"{origin}: key: expected a key path or a list of them")
    if any(k.startswith(RENDER_PREFIX) for k in keys) and not all(k.startswith(RENDER_PREFIX) for k in keys):
        raise UserError(f"{origin}: key: one axis cannot mix render options and scene keys")
    if not isinstance(values, list) or not values:
        raise UserError(f"{origin}: values: expected a non-empty list")
    if labels is None:
        labels = [format_value(v) for v in values]
    elif not isinstance(labels, list) or len(labels) != len(values):
        raise UserError(f"{origin}: labels: expected one label per value ({len(values)})")
    if len({json.dumps(v, sort_keys=True) for v in values}) != len(values):
        raise UserError(f"{origin}: values: each value once")
    return Axis(keys, list(values), [str(s) for s in labels], name or short_name(keys[0]))


def short_name(key: str) -> str:
    return key[len(RENDER_PREFIX):] if key.startswith(RENDER_PREFIX) else key.rsplit(".", 1)[-1]


def format_value(value) -> str:
    if isinstance(value, float) and value.is_integer() and abs(value) < 1e15:
        return str(int(value))
    return value if isinstance(value, str) else json.dumps(value, separators=(",", ":"))


def resolve_preset(name: str) -> Path | None:
    """A preset name in sweeps/, or a .json path holding a `vary`; None for anything else (a scene)."""
    builtin = PRESETS / f"{name}.json"
    if "/" not in name and not name.endswith(".json") and builtin.exists():
        return builtin
    path = Path(name)
    if path.suffix == ".json" and path.is_file():
        try:
            data = json.loads(path.read_text())
        except (OSError, json.JSONDecodeError):
            return None  # let the scene loader report it
        if isinstance(data, dict) and "vary" in data:
            return path
    return None


def preset_names() -> list:
    return sorted(p.stem for p in PRESETS.glob("*.json"))


def load_preset(path: Path) -> dict:
    try:
        data = json.loads(path.read_text())
    except json.JSONDecodeError as exc:
        raise UserError(f"{path}: not valid JSON: {exc.msg} at line {exc.lineno}") from None
    except OSError as exc:
        raise UserError(f"{path}: cannot read: {exc.strerror or exc}") from None
    if not isinstance(data, dict):
        raise UserError(f"{path}: (top level): must be an object")
    unknown = sorted(set(data) - PRESET_FIELDS)
    if unknown:
        raise UserError(f"{path}: {unknown[0]}: unknown field; a preset has {', '.join(sorted(PRESET_FIELDS))}")
    if not isinstance(data.get("scene"), str):
        raise UserError(f"{path}: scene: expected a scene name or path")
    return data


def preset_axes(data: dict, path: Path) -> list:
    vary = data.get("vary", [])
    if isinstance(vary, dict):
        vary = [{"key": k, "values": v} for k, v in vary.items()]
    if not isinstance(vary, list):
        raise UserError(f"{path}: vary: expected a list of {{key, values}} or an object of key -> values")
    axes = []
    for i, item in enumerate(vary):
        origin = f"{path}: vary[{i}]"
        if not isinstance(item, dict) or "key" not in item or "values" not in item:
            raise UserError(f"{origin}: expected an object with key and values")
        extra = set(item) - {"key", "values", "labels", "name"}
        if extra:
            raise UserError(f"{origin}: {sorted(extra)[0]}: unknown field")
        axes.append(make_axis(item["key"], item["values"], item.get("labels"), item.get("name"), origin))
    return axes


def preset_overrides(data: dict, path: Path) -> list:
    fixed = data.get("set", {})
    if isinstance(fixed, dict):
        return [f"{k}={json.dumps(v, separators=(',', ':'))}" for k, v in fixed.items()]
    if isinstance(fixed, list) and all(isinstance(s, str) for s in fixed):
        return list(fixed)
    raise UserError(f"{path}: set: expected an object of key -> value")


def build_sweep(target: str, cli_vary=(), cli_set=(), frame=None, frames=None, shader=None, view=None,
                size=None, render_args=()) -> Sweep:
    """A preset or a scene, with the command line's additions (its --vary axes come after the preset's)."""
    preset_path = resolve_preset(target)
    data, name = {}, Path(target).stem
    if preset_path is not None:
        data = load_preset(preset_path)
        axes = preset_axes(data, preset_path)
        fixed = preset_overrides(data, preset_path)
        scene = data["scene"]
        extra = data.get("render_args", [])
        if not isinstance(extra, list) or not all(isinstance(a, str) for a in extra):
            raise UserError(f"{preset_path}: render_args: expected a list of strings")
    else:
        axes, fixed, scene, extra = [], [], target, []
    axes += [parse_vary(v) for v in cli_vary]
    names = [a.name for a in axes]
    if len(set(names)) != len(names):
        raise UserError(f"--vary: two axes are both called {next(n for n in names if names.count(n) > 1)!r}; "
                        f"give one a name in a preset")
    frame = frame if frame is not None else data.get("frame", DEFAULT_FRAME)
    frames = frames if frames is not None else data.get("frames", frame + 1)
    if not isinstance(frame, int) or frame < 0:
        raise UserError(f"--frame: must be a frame number >= 0, got {frame!r}")
    if not isinstance(frames, int) or frames <= frame:
        raise UserError(f"--frames: must be more than --frame {frame}, got {frames!r}")
    render_args = list(extra) + list(render_args)
    if preset_path is None and view is None and not aims_camera(render_args, axes):
        render_args += AD_HOC_CAMERA
    return Sweep(name=name, scene=scene, fixed=fixed + list(cli_set), axes=axes, frame=frame, frames=frames,
                 shader=shader or data.get("shader", DEFAULT_SHADER), view=view or data.get("view", DEFAULT_VIEW),
                 size=size or data.get("size", DEFAULT_SIZE), render_args=render_args,
                 description=data.get("description", ""))


CAMERA_OPTIONS = ("--fit", "--view", "--camera-theta", "--camera-phi", "--camera-distance", "--camera-target")
# An ad-hoc sweep's tiles, unless a view or camera is given: the reference camera, aimed at the flat start, cuts
# the falling cloth off at the top edge, and a level one sees a flat cloth edge-on. Framed on the cloth (as the
# demo renders are) from 30 degrees above, as the write-up presets look.
AD_HOC_CAMERA = ["--fit", "--camera-phi", "60"]


def aims_camera(render_args: list, axes: list) -> bool:
    """Whether the render options or a varied render key already say where the camera goes."""
    given = [a.split("=")[0] for a in render_args] + [render_option(k) for a in axes for k in a.keys if a.is_render]
    return any(option in CAMERA_OPTIONS for option in given)


# --- the variants ------------------------------------------------------------------------------------------

def render_option(key: str) -> str:
    return "--" + key[len(RENDER_PREFIX):].replace("_", "-")


def expand(sweep: Sweep) -> list:
    """Every combination of the axes' values, the first axis slowest."""
    variants = []
    choices = [range(len(a.values)) for a in sweep.axes]
    for index, picks in enumerate(itertools.product(*choices)):
        overrides, render_args, values, labels = list(sweep.fixed), [], {}, {}
        for axis, pick in zip(sweep.axes, picks):
            value = axis.values[pick]
            values[axis.name], labels[axis.name] = value, axis.labels[pick]
            for key in axis.keys:
                if axis.is_render:
                    render_args += [render_option(key), format_value(value)]
                else:
                    overrides.append(f"{key}={json.dumps(value, separators=(',', ':'))}")
        variants.append(Variant(index, values, labels, overrides, render_args))
    return variants


def shown_frame(wanted: int, frame_count: int) -> int | None:
    """The frame a tile shows: the chosen one, or the last good one of a log that diverged before it."""
    if frame_count <= 0:
        return None
    return min(wanted, frame_count - 1)
