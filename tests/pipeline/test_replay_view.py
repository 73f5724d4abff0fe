"""What rerun shows first when a replay opens: the 3D view framed on the cloth over the whole run (colliders
included), colliders drawn just inside the cloth resting on them, the scene text beside the 3D view rather than
behind a tab, the plots' time axes linked, and no kernel loading in frame 1's wall time (it is in the run record,
and `clothsim info` says it)."""
from __future__ import annotations

import math

import numpy as np
import pytest
import rerun.blueprint as rrb

from pipeline.stages.rerun_blueprint import VIEW_ASPECT, VIEW_FOV_Y, default_blueprint, sample, view_bounds
from pipeline.stages.rerun_entities import collider_inset
from schemas.log import open_log


def _vector(batch) -> np.ndarray:
    return np.asarray(batch.as_arrow_array().to_pylist()[0], dtype=float)


def _eye(blueprint):
    eye = blueprint.root_container.contents[0].properties["EyeControls3D"]
    return _vector(eye.position), _vector(eye.look_target)


def _views(container):
    for item in container.contents:
        if hasattr(item, "contents") and not isinstance(item, rrb.View):
            yield item
            yield from _views(item)
        else:
            yield item


def test_the_view_holds_every_frame_of_the_run_and_the_sphere(golden_dir):
    log = open_log(golden_dir / "sphere.mcap")
    lower, upper = view_bounds(log, range(log.frame_count))
    sphere = log.scene["sphere"][0]
    points = np.concatenate([f.positions for f in log.frames()] +
                            [np.asarray(sphere["origin"]) + sphere["radius"] * np.eye(3) * s for s in (1, -1)])
    slack = 0.02 * np.linalg.norm(upper - lower)  # a sample of frames: the smooth motion between them is covered
    assert np.all(points >= lower - slack) and np.all(points <= upper + slack)
    position, target = _eye(default_blueprint((lower, upper)))
    np.testing.assert_allclose(target, (lower + upper) / 2)
    forward = (target - position) / np.linalg.norm(target - position)
    right = np.cross(forward, (0, 1, 0))
    right /= np.linalg.norm(right)
    up = np.cross(right, forward)
    tan_v = math.tan(VIEW_FOV_Y / 2)
    fits = []
    for corner in np.array(np.meshgrid(*zip(lower, upper))).T.reshape(-1, 3):  # every corner in the view
        to = corner - position
        depth = np.dot(to, forward)
        assert abs(np.dot(to, up)) / depth <= tan_v and abs(np.dot(to, right)) / depth <= tan_v * VIEW_ASPECT
        fits.append(max(abs(np.dot(to, up)) / depth / tan_v, abs(np.dot(to, right)) / depth / tan_v / VIEW_ASPECT))
    assert max(fits) > 0.85  # and it fills the view: no farther than it must be
    far = _eye(default_blueprint((lower - 5, upper + 5)))[0]  # a larger box is seen from further away
    assert np.linalg.norm(far - target) > 2 * np.linalg.norm(position - target)


def test_the_bounds_come_from_a_sample_of_the_frames():
    assert sample(range(10)) == list(range(10))
    picked = sample(range(1000), 48)
    assert len(picked) == 48 and picked[0] == 0 and picked[-1] == 999


def test_scene_text_is_beside_the_3d_view_and_the_plots_share_a_time_axis():
    blueprint = default_blueprint()
    everything = list(_views(blueprint.root_container))
    assert not any(isinstance(item, rrb.Tabs) for item in everything)  # nothing needs a click to be seen
    assert isinstance(blueprint.root_container.contents[0], rrb.Spatial3DView)
    assert any(isinstance(item, rrb.TextDocumentView) for item in blueprint.root_container.contents[1].contents)
    plots = [item for item in everything if isinstance(item, rrb.TimeSeriesView)]
    assert len(plots) == 5
    assert all(str(p.properties["TimeAxis"].link.as_arrow_array().to_pylist()) == "[2]" for p in plots)  # global


def test_colliders_are_inset_by_more_than_the_clothes_chords_sag(golden_dir):
    log = open_log(golden_dir / "sphere.mcap")
    sphere, inset = log.scene["sphere"][0], collider_inset(log)
    origin, radius = np.asarray(sphere["origin"]), sphere["radius"]
    frame = log.frame(log.frame_count - 1)
    centroids = frame.positions[log.topology.triangles].mean(axis=1)  # the deepest part of each triangle, nearly
    touching = np.linalg.norm(frame.positions - origin, axis=1) < radius + 0.01
    assert touching.sum() > 20  # the cloth rests on the sphere at the end
    assert np.linalg.norm(centroids - origin, axis=1).min() > radius - inset  # the drawn sphere never pokes out
    assert inset < 0.05 * radius


class _Clock:
    """A perf_counter that moves only when the test says: the first substeps this process runs cost LOAD
    seconds (numba loading the kernels), every substep after that STEP."""
    LOAD, STEP = 7.0, 1e-3

    def __init__(self):
        self.now, self.loaded = 100.0, False

    def perf_counter(self) -> float:
        return self.now

    def charge(self, substeps: int) -> None:
        self.now += substeps * self.STEP + (0.0 if self.loaded else self.LOAD)
        self.loaded = True


def test_frame_1_holds_no_kernel_loading_which_info_reports(tmp_path, monkeypatch, run_cli, pinned_grid):
    """The kernels' load is paid before frame 0 (run_to_log warms up a spare simulator), kept in the run
    record as warm_up_s, and printed by `clothsim info`; every frame's wall time is its own substeps only."""
    import sim.simulator
    from pipeline.stages.simulate import run_to_log
    from schemas.log import LogWriter
    clock, advance = _Clock(), sim.simulator.Simulator.advance

    def timed_advance(self, count):
        clock.charge(count)
        advance(self, count)

    monkeypatch.setattr(sim.simulator, "time", clock)
    monkeypatch.setattr(sim.simulator.Simulator, "advance", timed_advance)
    scene = pinned_grid(8, 5e3)
    log_path = tmp_path / "p.mcap"
    with open(log_path, "wb") as stream:
        result = run_to_log(scene, "pinned2", 6, LogWriter(stream))
    substeps = scene["simulation"]["simulation_steps"]
    assert result.warm_up_s >= clock.LOAD  # the load, and the spare's own substeps
    log = open_log(log_path)
    assert float(log.run["warm_up_s"]) == pytest.approx(result.warm_up_s)
    wall = [s["wall_time"] for s in log.iter_stats()]
    assert wall[0] == 0.0 and wall[1:] == pytest.approx([substeps * clock.STEP] * 5, rel=1e-5)  # float32
    info = run_cli("info", str(log_path))
    assert info.returncode == 0 and f"loaded in {result.warm_up_s:.2f} s before frame 0" in info.stdout
