"""The default rerun layout for a replayed log: the 3D scene on the left, framed on the cloth over the whole run;
on the right the scene text (in view, not behind a tab) over one plot per solver figure, their time axes linked,
so a newcomer sees the cloth moving and its energy and contacts without arranging anything.

The framing needs the box the cloth sweeps before the first frame is sent (the blueprint goes with the sinks),
while frames stream in batches: `view_bounds` reads an even sample of the chosen frames first, a cheap pass."""
from __future__ import annotations

import math

import numpy as np
import rerun.blueprint as rrb

from pipeline.stages.rerun_entities import PLOTS, SCENE_DOCUMENT, WORLD

BOUNDS_SAMPLE = 48  # frames read to find the box the cloth sweeps: the motion is smooth, the margin covers the rest
VIEW_FOV_Y = math.radians(50.0)  # a little narrower than rerun's own (about 55 degrees), so the box fits
VIEW_ASPECT = 1.2  # the narrowest the 3D view (3/5 of the window's width) is likely to be, width over height
VIEW_DIRECTION = np.array([1.4, 1.2, 2.0]) / np.linalg.norm([1.4, 1.2, 2.0])  # front, a little above and right
MARGIN = 1.1


def sample(frames, count: int = BOUNDS_SAMPLE) -> list:
    """Up to `count` frames evenly spread over `frames`, the first and last included."""
    frames = list(frames)
    if len(frames) <= count:
        return frames
    picks = np.linspace(0, len(frames) - 1, count).round().astype(int)
    return [frames[i] for i in sorted(set(picks))]


def _sampled_positions(log, frames):
    for index in sample(frames):
        try:
            yield log.frame(index).positions
        except Exception:  # unreadable here is reported by the replay itself, frame by frame
            continue


def view_bounds(log, frames, cloth=()) -> tuple | None:
    """(lower, upper) of the cloth over a sample of `frames` (and the `cloth` positions given) and of the scene's
    spheres and meshes and, for each plane, the point of it under the cloth; None when no sampled frame reads (the
    replay then says why)."""
    lower, upper = np.full(3, np.inf), np.full(3, -np.inf)
    for positions in (*cloth, *_sampled_positions(log, frames)):
        lower, upper = np.minimum(lower, positions.min(axis=0)), np.maximum(upper, positions.max(axis=0))
    if not np.all(np.isfinite(lower)):
        return None
    for sphere in log.scene.get("sphere") or []:
        origin, radius = np.asarray(sphere["origin"], dtype=np.float64), float(sphere["radius"])
        lower, upper = np.minimum(lower, origin - radius), np.maximum(upper, origin + radius)
    for collider in log.colliders:
        if collider.kind == "mesh":
            lower, upper = np.minimum(lower, collider.vertices.min(0)), np.maximum(upper, collider.vertices.max(0))
    centre = (lower + upper) / 2
    for plane in log.scene.get("plane") or []:
        n = np.asarray(plane["normal"], dtype=np.float64)
        n /= np.linalg.norm(n)
        foot = centre - np.dot(centre - np.asarray(plane["point"], dtype=np.float64), n) * n
        lower, upper = np.minimum(lower, foot), np.maximum(upper, foot)
    return lower, upper


def live_bounds(log, first) -> tuple:
    """view_bounds for a run still being made, of which only the first frame is known: the cloth there and
    swept along gravity by its larger side (as far as it can hang from a pin), with the colliders."""
    gravity = np.asarray(log.scene.get("simulation", {}).get("gravity", (0.0, -9.8, 0.0)), dtype=np.float64)
    cloth = log.scene["cloth"]
    norm = float(np.linalg.norm(gravity))
    drop = gravity / norm * max(cloth["width"], cloth["height"]) if norm > 0 else np.zeros(3)
    return view_bounds(log, (), cloth=[first, first + drop])


def view_distance(lower, upper) -> float:
    """How far from the box's centre, along VIEW_DIRECTION, every corner of the box is in view (VIEW_FOV_Y
    high, VIEW_ASPECT times that wide, with MARGIN to spare): tighter than the box's bounding sphere."""
    lower, upper = np.asarray(lower, dtype=np.float64), np.asarray(upper, dtype=np.float64)
    forward = -VIEW_DIRECTION
    right = np.cross(forward, (0.0, 1.0, 0.0))
    right /= np.linalg.norm(right)
    up = np.cross(right, forward)
    tan_v = math.tan(VIEW_FOV_Y / 2) / MARGIN
    tan_h = tan_v * VIEW_ASPECT
    corners = np.array(np.meshgrid(*zip(lower, upper))).T.reshape(-1, 3) - (lower + upper) / 2
    x, y, z = corners @ right, corners @ up, corners @ forward  # z: how much farther than the centre
    return max(float(np.max(np.maximum(np.abs(y) / tan_v, np.abs(x) / tan_h) - z)), 0.1)


def eye_for(lower, upper) -> rrb.EyeControls3D:
    """A camera looking at the box's centre from VIEW_DIRECTION, as close as keeps the whole box in view."""
    lower, upper = np.asarray(lower, dtype=np.float64), np.asarray(upper, dtype=np.float64)
    centre = (lower + upper) / 2
    distance = view_distance(lower, upper)
    return rrb.EyeControls3D(position=tuple(float(v) for v in centre + distance * VIEW_DIRECTION),
                             look_target=tuple(float(v) for v in centre), eye_up=(0, 1, 0))


def default_blueprint(bounds=((0.0, 0.0, 0.0), (1.0, 1.0, 1.0)), plots=PLOTS) -> rrb.Blueprint:
    scene = rrb.Spatial3DView(origin=WORLD, name="cloth", eye_controls=eye_for(*bounds))
    linked = rrb.TimeAxis(link=rrb.components.LinkAxis.LinkToGlobal)  # every plot shows the same frames
    charts = [rrb.TimeSeriesView(origin=origin, name=title, axis_x=linked) for title, origin in plots]
    side = rrb.Vertical(rrb.TextDocumentView(origin=SCENE_DOCUMENT, name="scene and solver"), *charts,
                        row_shares=[2.2] + [1] * len(charts))
    return rrb.Blueprint(
        rrb.Horizontal(scene, side, column_shares=[3, 2]),
        rrb.BlueprintPanel(state="collapsed"),
        rrb.SelectionPanel(state="collapsed"),
        rrb.TimePanel(state="expanded"),
    )
