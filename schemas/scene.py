"""Load, override and validate scene files against `scene.schema.json`.

A loaded scene is a plain dict in the reference's own keys, with every default of the `simulation` block
filled in, `sphere`/`plane` always lists and plane normals unit length, so `sim` can build from it without
knowing anything about files or schemas.
"""
from __future__ import annotations

import copy
import json
import math
from functools import lru_cache
from pathlib import Path

from schemas.scene_motion import motion_problem, normalise_wind

SCHEMA_PATH = Path(__file__).with_name("scene.schema.json")
BUILTIN_SCENES = Path(__file__).resolve().parent.parent / "scenes"


class SceneError(ValueError):
    """A scene that cannot be used; the message is one line naming the file and the key path."""


@lru_cache(maxsize=1)
def scene_schema() -> dict:
    return json.loads(SCHEMA_PATH.read_text())


def builtin_scene_names() -> list[str]:
    return sorted(p.stem for p in BUILTIN_SCENES.glob("*.json"))


def scene_source(path: Path) -> str:
    """How a log names its scene: built-in scenes are named the same on every machine, so logs of them stay
    byte-identical."""
    return f"scenes/{path.name}" if path.resolve().parent == BUILTIN_SCENES else str(path)


def resolve_scene(name_or_path: str | Path) -> Path:
    """A bare name is a built-in scene; anything else is a path."""
    text = str(name_or_path)
    candidate = Path(text)
    if candidate.suffix != ".json" and "/" not in text and not candidate.exists():
        builtin = BUILTIN_SCENES / f"{text}.json"
        if builtin.exists():
            return builtin
        raise SceneError(f"{text}: no such scene file, and not a built-in scene ({', '.join(builtin_scene_names())})")
    return candidate


def _key_path(parts) -> str:
    out = ""
    for part in parts:
        out += f"[{part}]" if isinstance(part, int) else (f".{part}" if out else str(part))
    return out or "(top level)"


def parse_override(text: str) -> tuple[list[str], object]:
    """`cloth.ks=5000` -> (['cloth', 'ks'], 5000). The value is JSON where it parses, else a string."""
    if "=" not in text:
        raise SceneError(f"--set {text}: expected KEY.PATH=VALUE")
    key, raw = text.split("=", 1)
    parts = [p for p in key.strip().split(".")]
    if not all(parts):
        raise SceneError(f"--set {text}: empty key in '{key}'")
    try:
        value = json.loads(raw)
    except json.JSONDecodeError:
        value = raw
    return parts, value


def apply_overrides(raw: dict, overrides) -> dict:
    scene = copy.deepcopy(raw)
    for text in overrides:
        parts, value = parse_override(text)
        node = scene
        for i, part in enumerate(parts[:-1]):
            child = node.get(part) if isinstance(node, dict) else None
            if child is None:
                child = node[part] = {}
            if not isinstance(child, dict):
                raise SceneError(f"--set {text}: {_key_path(parts[: i + 1])} is not an object")
            node = child
        node[parts[-1]] = value
    return scene


class _NotFinite(Exception):
    def __init__(self, path, value):
        self.path, self.value = path, value


def _check_finite(node, path):
    if isinstance(node, float) and not math.isfinite(node):
        raise _NotFinite(path, node)
    if isinstance(node, dict):
        for k, v in node.items():
            _check_finite(v, path + [k])
    elif isinstance(node, list):
        for i, v in enumerate(node):
            _check_finite(v, path + [i])


def _fill_defaults(scene: dict) -> dict:
    props = scene_schema()["properties"]["simulation"]["properties"]
    sim = scene.setdefault("simulation", {})
    for key, spec in props.items():
        if "default" in spec:  # wind has none: a scene without it is read as it was before wind existed
            sim.setdefault(key, copy.deepcopy(spec["default"]))
    if sim["self_collision"] is True:
        sim["self_collision"] = "reference"
    for key in ("sphere", "plane"):
        value = scene.get(key)
        scene[key] = [] if value is None else (value if isinstance(value, list) else [value])
    scene["cloth"].setdefault("pinned", [])
    return scene


def _blame(origin: str, path, overrides) -> str:
    """The origin of a bad value at key `path`: the override that set it (or made the object it is in),
    else the file. A user who typed --set cloth.ks=-5 is told so, not sent to a file that says 5000."""
    path = list(path)
    for text in reversed(overrides):  # the last override of a key is the one that counts
        parts, _ = parse_override(text)
        n = min(len(parts), len(path))
        if parts[:n] == path[:n] and n:
            return f"{origin}, with {text.strip()}"
    return origin


def validate_scene(raw: object, origin: str = "<scene>", overrides=()) -> dict:
    """Validate a parsed scene and return it normalised; raise SceneError naming origin and key path (and
    the override, of `overrides` applied to the file, that set a bad value)."""
    import jsonschema  # here: the stages that only read logs never validate a scene, and it takes 40 ms
    validator = jsonschema.Draft202012Validator(scene_schema())
    error = jsonschema.exceptions.best_match(validator.iter_errors(raw))
    if error is not None:
        message = error.message if len(error.message) <= 160 else error.message[:157] + "..."
        where = _blame(origin, error.absolute_path, overrides)
        raise SceneError(f"{where}: {_key_path(error.absolute_path)}: {message}")
    try:
        _check_finite(raw, [])
    except _NotFinite as exc:
        raise SceneError(f"{_blame(origin, exc.path, overrides)}: {_key_path(exc.path)}: {exc.value} is not a "
                         f"finite number") from None
    scene = _fill_defaults(copy.deepcopy(raw))
    cloth = scene["cloth"]
    nw, nh = cloth["num_width_points"], cloth["num_height_points"]
    for i, (x, y) in enumerate(cloth["pinned"]):
        if x >= nw or y >= nh:  # a grid made smaller is as much to blame as the pin
            where = _blame(origin, ["cloth", "pinned", i], overrides)
            if where == origin:
                where = _blame(origin, ["cloth", "num_width_points" if x >= nw else "num_height_points"], overrides)
            raise SceneError(f"{where}: cloth.pinned[{i}]: [{x}, {y}] is off the {nw}x{nh} grid")
    problem = motion_problem(scene)
    if problem is not None:
        path, message = problem
        raise SceneError(f"{_blame(origin, path, overrides)}: {_key_path(path)}: {message}")
    normalise_wind(scene)
    for i, plane in enumerate(scene["plane"]):
        norm = math.sqrt(sum(c * c for c in plane["normal"]))
        if not norm > 0 or not math.isfinite(norm):
            raise SceneError(f"{_blame(origin, ['plane', i, 'normal'], overrides)}: plane[{i}].normal: must be a "
                             f"non-zero vector")
        plane["normal"] = [c / norm for c in plane["normal"]]
    return scene


def resize_overrides(name_or_path: str | Path, points: int, height_points: int | None = None) -> list[str]:
    """`--set` overrides that give a scene's cloth points x height_points masses (default square), each pin
    moved to the same place on the new grid, so corners stay corners (pinned2 at 16x16 pins [0,0], [15,0])."""
    scene, _ = load_scene(name_or_path)
    cloth = scene["cloth"]
    nw, nh = cloth["num_width_points"], cloth["num_height_points"]
    height_points = points if height_points is None else height_points
    pins = [[round(x * (points - 1) / (nw - 1)), round(y * (height_points - 1) / (nh - 1))]
            for x, y in cloth["pinned"]]
    return [f"cloth.num_width_points={points}", f"cloth.num_height_points={height_points}",
            f"cloth.pinned={json.dumps(pins)}"]


def load_scene(name_or_path: str | Path, overrides=()) -> tuple[dict, Path]:
    """Read a scene file (or built-in name), apply `--set` overrides and validate. Returns (scene, path)."""
    path = resolve_scene(name_or_path)
    try:
        text = path.read_text()
    except FileNotFoundError:
        raise SceneError(f"{path}: no such scene file") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise SceneError(f"{path}: cannot read: {exc.__class__.__name__}: {exc}") from None
    try:
        raw = json.loads(text)
    except json.JSONDecodeError as exc:
        raise SceneError(f"{path}: not valid JSON: {exc.msg} at line {exc.lineno} column {exc.colno}") from None
    except RecursionError:
        raise SceneError(f"{path}: not valid JSON: nested too deeply") from None
    if overrides:
        if not isinstance(raw, dict):
            raise SceneError(f"{path}: (top level): must be an object")
        raw = apply_overrides(raw, overrides)
    return validate_scene(raw, str(path), overrides), path
