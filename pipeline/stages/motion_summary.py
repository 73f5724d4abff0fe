"""What moves in a scene, in words: `clothsim info` lists it (and a still scene says nothing)."""
from __future__ import annotations

import math

from pipeline.stages.collider_motion import COLLIDER_KEYS, is_still


def _path_words(path: dict) -> str:
    keys = path["keyframes"]
    last = keys[-1]
    words = [f"{len(keys)} keyframes over {keys[0]['t']:g}..{last['t']:g} s"]
    offset = last.get("offset", [0, 0, 0])
    if any(offset):
        words.append(f"to offset [{', '.join(f'{c:g}' for c in offset)}] m")
    rotation = last.get("rotation", [0, 0, 0])
    if any(rotation):
        words.append(f"rotation [{', '.join(f'{c:g}' for c in rotation)}] deg")
    if path.get("repeat"):
        words.append("repeating")
    return ", ".join(words)


def what_moves(scene: dict) -> list[str]:
    """One line per moving thing: each moving collider, each group of moving pins, the wind."""
    lines = []
    for key in COLLIDER_KEYS:
        for i, entry in enumerate(scene.get(key) or []):
            motion = entry.get("motion")
            if motion is not None and not is_still(motion):
                lines.append(f"{key}[{i}]: {_path_words(motion)}")
    cloth = scene["cloth"]
    for i, group in enumerate(cloth.get("pin_motion") or []):
        if not is_still(group):
            count = len(group["pins"]) if group.get("pins") is not None else len(cloth.get("pinned", []))
            lines.append(f"cloth.pin_motion[{i}]: {count} pinned mass(es), {_path_words(group)}")
    wind = scene.get("simulation", {}).get("wind")
    if wind is not None and wind.get("drag", 0) > 0:
        v = wind["velocity"]
        speed = math.sqrt(sum(c * c for c in v))
        text = f"wind: {speed:g} m/s" + (f" along [{', '.join(f'{c / speed:.3g}' for c in v)}]" if speed else
                                         " (still air)") + f", drag {wind['drag']:g}"
        gust = wind.get("gust")
        if gust and gust.get("amplitude", 0) > 0:
            text += f", gusts +-{100 * gust['amplitude']:g} % about every {gust.get('period', 1.0):g} s"
        lines.append(text)
    return lines
