"""Load, override and validate scene files against `scene.schema.json`.

A loaded scene is a plain dict in the reference's own keys, with every default of the `simulation` block
filled in, `sphere`/`plane` always lists and plane normals unit length, so `sim` can build from it without
knowing anything about files or schemas. A `mesh` key, where given, is a list too, each entry's file read
and checked here (schemas.meshes), its transform's defaults filled in and its absolute path in `resolved_file`.
"""
from __future__ import annotations

import copy
import json
import math
import re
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


_INDEXED = re.compile(r"^([^\[\]]+)((?:\[\d+\])*)$")


def parse_override(text: str) -> tuple[list, object]:
    """`cloth.ks=5000` -> (['cloth', 'ks'], 5000); `mesh[0].scale=2` -> (['mesh', 0, 'scale'], 2). The value is
    JSON where it parses, else a string."""
    if "=" not in text:
        raise SceneError(f"--set {text}: expected KEY.PATH=VALUE")
    key, raw = text.split("=", 1)
    parts = []
    for name in key.strip().split("."):
        match = _INDEXED.match(name)
        if not name or match is None:
            raise SceneError(f"--set {text}: empty key in '{key}'" if not name else
                             f"--set {text}: '{name}' is not a key or key[index]")
        parts.append(match.group(1))
        parts.extend(int(i) for i in re.findall(r"\d+", match.group(2)))
    try:
        value = json.loads(raw)
    except json.JSONDecodeError:
        value = raw
    return parts, value


def _child(node, part, following, text, parts, i):
    """The value at `part` of node, made an object where it is missing. Indexing a single object makes it a
    list of one (`mesh[0]` of a scene whose `mesh` is one object), as loading does anyway."""
    if isinstance(part, int):
        if not isinstance(node, list) or part >= len(node):
            size = len(node) if isinstance(node, list) else 0
            raise SceneError(f"--set {text}: {_key_path(parts[: i + 1])}: no such item (there are {size})")
        return node[part]
    child = node.get(part)
    if child is None:
        child = node[part] = [] if isinstance(following, int) else {}
    elif isinstance(following, int) and isinstance(child, dict):
        child = node[part] = [child]
    return child


def apply_overrides(raw: dict, overrides) -> dict:
    scene = copy.deepcopy(raw)
    for text in overrides:
        parts, value = parse_override(text)
        node = scene
        for i, part in enumerate(parts[:-1]):
            node = _child(node, part, parts[i + 1], text, parts, i)
            if not isinstance(node, dict if isinstance(parts[i + 1], str) else list):
                kind = "an object" if isinstance(parts[i + 1], str) else "a list"
                raise SceneError(f"--set {text}: {_key_path(parts[: i + 1])} is not {kind}")
        last = parts[-1]
        if isinstance(last, int) and last >= len(node):
            raise SceneError(f"--set {text}: {_key_path(parts)}: no such item (there are {len(node)})")
        node[last] = value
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
    if "mesh" in scene:  # only where given: a scene of the reference's keys stays the reference's, in every log
        scene["mesh"] = scene["mesh"] if isinstance(scene["mesh"], list) else [scene["mesh"]]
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


def validate_scene(raw: object, origin: str = "<scene>", overrides=(), base: Path | None = None) -> dict:
    """Validate a parsed scene and return it normalised; raise SceneError naming origin and key path (and
    the override, of `overrides` applied to the file, that set a bad value). Mesh files are read relative to
    `base` (the scene file's folder; the working directory when not given) and checked here."""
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
    _check_meshes(scene, origin, overrides, Path.cwd() if base is None else base)
    return scene


def _check_meshes(scene: dict, origin: str, overrides, base: Path) -> None:
    from schemas.meshes import MeshFileError, load_mesh, normalise_entry
    for i, entry in enumerate(scene.get("mesh", [])):
        normalise_entry(entry, base)
        try:
            load_mesh(entry)
        except MeshFileError as exc:  # the file, or its placement (a vertex sent past MAX_COORDINATE)
            where = next((w for w in (_blame(origin, ["mesh", i, key], overrides)
                                      for key in ("file", "scale", "rotation", "origin")) if w != origin), origin)
            raise SceneError(f"{where}: mesh[{i}].file: {entry['file']}: {exc}") from None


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
    return validate_scene(raw, str(path), overrides, path.resolve().parent), path
