"""What the JSON Schema cannot say about a scene's moving parts: keyframe times in order, pins that are
pinned, a wind speed turned into a velocity. Each problem is a (key path, message) for schemas.scene to word."""
from __future__ import annotations

import math

COLLIDER_KEYS = ("sphere", "plane", "mesh")  # the scene lists whose entries may carry a `motion`


def motion_paths(scene: dict):
    """(key path, path dict) of every keyframed path of a scene, collider motions then pin motions."""
    for key in COLLIDER_KEYS:
        for i, entry in enumerate(scene.get(key) or []):
            if isinstance(entry, dict) and entry.get("motion") is not None:
                yield [key, i, "motion"], entry["motion"]
    for i, group in enumerate(scene["cloth"].get("pin_motion") or []):
        yield ["cloth", "pin_motion", i], group


def motion_problem(scene: dict):
    """The first (key path, message) wrong with the scene's motions and wind, else None."""
    for path, motion in motion_paths(scene):
        keys = motion["keyframes"]
        for k in range(1, len(keys)):
            if keys[k]["t"] < keys[k - 1]["t"]:
                return (path + ["keyframes", k, "t"],
                        f"{keys[k]['t']} goes back in time (keyframes[{k - 1}].t is {keys[k - 1]['t']})")
    cloth = scene["cloth"]
    pinned = {tuple(p) for p in cloth["pinned"]}
    owner = {}
    for i, group in enumerate(cloth.get("pin_motion") or []):
        pins = group.get("pins")
        if pins is None:
            if not pinned:
                return ["cloth", "pin_motion", i], "moves every pinned mass, and the cloth has none"
            pins = [list(p) for p in pinned]
        for j, pin in enumerate(pins):
            where = ["cloth", "pin_motion", i, "pins", j] if group.get("pins") is not None else \
                ["cloth", "pin_motion", i]
            if tuple(pin) not in pinned:
                return where, f"{list(pin)} is not a pinned mass (not in cloth.pinned)"
            if tuple(pin) in owner:
                return where, f"{list(pin)} already moves with cloth.pin_motion[{owner[tuple(pin)]}]"
            owner[tuple(pin)] = i
    wind = scene["simulation"].get("wind")
    if wind is not None and "speed" in wind:
        norm = math.sqrt(sum(c * c for c in wind["velocity"]))
        if not norm > 0:
            return ["simulation", "wind", "velocity"], "must be a non-zero direction when wind.speed is given"
    return None


def normalise_wind(scene: dict) -> None:
    """simulation.wind.speed given: velocity becomes its direction at that speed (so a sweep can vary a
    number)."""
    wind = scene["simulation"].get("wind")
    if wind is not None and "speed" in wind:
        norm = math.sqrt(sum(c * c for c in wind["velocity"]))
        wind["velocity"] = [c / norm * float(wind["speed"]) for c in wind["velocity"]]
