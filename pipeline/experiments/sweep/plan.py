"""A sweep's plan: each variant's log and tile named by content, and the tasks to run (one per distinct log),
with what the cache already holds left out.

A log is named by the hash of its normalised scene and frame count plus its values, a tile by its log and
the render settings, so a variant whose log already exists for the same scene content is not simulated
again, and variants that differ only in how they are rendered share one log."""
from __future__ import annotations

import hashlib
import json
import re
import time
from pathlib import Path

from pipeline.errors import UserError
from pipeline.experiments.sweep.spec import CACHE_FORMAT, Sweep, format_value


def _canonical(node):
    """150 and 150.0 are the same scene: numbers hash as floats (booleans stay booleans)."""
    if isinstance(node, dict):
        return {k: _canonical(v) for k, v in node.items()}
    if isinstance(node, list):
        return [_canonical(v) for v in node]
    if isinstance(node, (int, float)) and not isinstance(node, bool):
        return float(node)
    return node


def scene_hash(scene: dict, frames: int) -> str:
    """The content a log depends on: the normalised scene (its simulation block is the solver's settings)."""
    text = json.dumps({"format": CACHE_FORMAT, "scene": _canonical(scene), "frames": frames}, sort_keys=True,
                      separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()


def readable(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9.=+-]+", "-", text).strip("-")[:40]


def name_variants(sweep: Sweep, variants: list) -> None:
    """Load each variant's scene; name its log by the content hash and its scene values, its tile by the log
    and the render settings."""
    from schemas.scene import SceneError, load_scene
    try:  # the scene itself and the fixed overrides must load: that is the user's to fix, not a variant's
        load_scene(sweep.scene, sweep.fixed)
    except SceneError as exc:
        raise UserError(str(exc)) from None
    scene_axes = [a for a in sweep.axes if not a.is_render]
    for v in variants:
        try:
            v.scene = load_scene(sweep.scene, v.overrides)[0]
        except SceneError as exc:
            v.error = str(exc)
            continue
        digest = scene_hash(v.scene, sweep.frames)
        parts = [readable(f"{a.name}={format_value(v.values[a.name])}") for a in scene_axes]
        v.log_name = "_".join([digest[:12]] + parts) + ".mcap"
        look = json.dumps([sweep.frame, sweep.shader, sweep.view, sweep.size, sweep.render_args, v.render_args])
        v.tile_name = f"{v.log_name[:-5]}_{hashlib.sha256(look.encode()).hexdigest()[:8]}.png"


def check_look(sweep: Sweep) -> None:
    """Shader and view names are checked before anything runs, not found wrong in every tile."""
    from render.camera import VIEWS
    from render.renderer import SHADERS
    for option, known, fixed in (("shader", SHADERS, sweep.shader), ("view", VIEWS, sweep.view)):
        names = [fixed] + [v for a in sweep.axes if f"render.{option}" in a.keys for v in a.values]
        unknown = [n for n in names if n not in known]
        if unknown:
            raise UserError(f"--{option}: unknown {option} {unknown[0]!r}; choose from {', '.join(known)}")
    try:
        width, height = (int(v) for v in sweep.size.lower().split("x"))
        assert width > 0 and height > 0
    except (ValueError, AssertionError):
        raise UserError(f"--size: expected WIDTHxHEIGHT such as 320x240, got {sweep.size!r}") from None


def finished_log(path: Path, frames: int) -> bool:
    """A cached log counts if it reads, and it ran all its frames or diverged (that too is its result)."""
    if not path.is_file():
        return False
    from schemas.log import LogError, open_log
    try:
        log = open_log(path)
    except (LogError, OSError):
        return False
    status = log.run.get("status")
    return (status == "complete" and log.frame_count == frames) or status == "diverged"


def tile_args(sweep: Sweep, v) -> list:
    """`clothsim render` options of a variant's tile: the sweep's, then the variant's own."""
    return ["--shader", sweep.shader, "--view", sweep.view, "--size", sweep.size, *sweep.render_args,
            *v.render_args]


def plan_tasks(sweep: Sweep, variants: list, source: str, log_dir: Path, tile_dir: Path, render: bool,
               force: bool, shares_files: bool, threads: int) -> tuple[list, list, int]:
    """(tasks, each with the variants it covers, as (task, members); variants already complete from the
    cache; how many logs were cached). Variants whose scene does not load are marked failed here."""
    groups = {}
    for v in variants:
        if v.error:
            v.result = {"outcome": "failed", "reason": v.error}
        else:
            groups.setdefault(v.log_name, []).append(v)
    tasks, done, cached_logs = [], [], 0
    for log_name, members in groups.items():
        log_path = log_dir / log_name
        cached = not force and finished_log(log_path, sweep.frames)
        renders = {}
        if render:
            for v in members:
                if force or not cached or not (tile_dir / v.tile_name).exists():
                    renders[v.tile_name] = {"tile": v.tile_name, "frame": sweep.frame, "args": tile_args(sweep, v)}
        if cached:
            cached_logs += 1
            for v in members:
                v.result["cached"] = True
            if not renders:
                done += members
                continue
        task = {"log_name": log_name, "scene": members[0].scene, "source": source, "frames": sweep.frames,
                "measure_frame": sweep.frame, "simulate": not cached, "renders": list(renders.values()),
                "threads": threads, "log_path": str(log_path.resolve()) if shares_files else None,
                "planned_at": time.time()}
        if cached:
            from schemas.log import open_log
            task["frame_count"] = open_log(log_path).frame_count
            if not shares_files:
                task["log_bytes"] = log_path.read_bytes()
        tasks.append((task, members))
    return tasks, done, cached_logs
