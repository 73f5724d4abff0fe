"""The default rerun layout for a replayed log: the 3D scene on the left, one plot per solver figure on the right,
so a newcomer sees the cloth moving and its energy and contacts without arranging anything."""
from __future__ import annotations

import rerun.blueprint as rrb

from pipeline.stages.rerun_entities import PLOTS, SCENE_DOCUMENT, WORLD


def default_blueprint(look_target=(0.5, 0.5, 0.5)) -> rrb.Blueprint:
    # the cloth spans [0, 1] on its two axes: look at it from the front, a little above, far enough to see it whole
    tx, ty, tz = look_target
    eye = rrb.EyeControls3D(position=(tx + 1.4, ty + 1.2, tz + 2.0), look_target=(tx, ty, tz), eye_up=(0, 1, 0))
    scene = rrb.Tabs(
        rrb.Spatial3DView(origin=WORLD, name="cloth", eye_controls=eye),
        rrb.TextDocumentView(origin=SCENE_DOCUMENT, name="scene and solver"),
        active_tab=0,
    )
    plots = rrb.Vertical(*[rrb.TimeSeriesView(origin=origin, name=title) for title, origin in PLOTS])
    return rrb.Blueprint(
        rrb.Horizontal(scene, plots, column_shares=[3, 2]),
        rrb.BlueprintPanel(state="collapsed"),
        rrb.SelectionPanel(state="collapsed"),
        rrb.TimePanel(state="expanded"),
    )
