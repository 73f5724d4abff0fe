"""Log schema 4: /colliders/poses holds every collider's pose at every frame of a moving scene (issue 23)."""
from __future__ import annotations

import numpy as np

from pipeline.stages.simulate import run_to_log
from schemas.log import TOPIC_POSES, LogWriter, open_log
from sim import build_model
from sim.kernels.paths import poses_at

MOTION = {"keyframes": [{"t": 0.0}, {"t": 0.2, "offset": [0.3, 0.0, 0.1], "rotation": [0, 0, 45]}]}


def _log(tmp_path, scene, frames=25):
    path = tmp_path / "moving.mcap"
    with open(path, "wb") as stream:
        run_to_log(scene, "<test>", frames, LogWriter(stream))
    return open_log(path)


def test_every_frame_holds_each_colliders_pose(tmp_path, make_scene):
    scene = make_scene(sphere=[{"origin": [0.5, 0.5, 0.5], "radius": 0.2, "friction": 0.3, "motion": MOTION}],
                       plane=[{"point": [0, 0.1, 0], "normal": [0, 1, 0], "friction": 0.5}])
    log = _log(tmp_path, scene)
    assert log.colliders_move and log.schema_version == 4
    paths = build_model(scene).paths
    for frame in (0, 9, 18, 24):
        names, poses = log.collider_poses(frame)
        assert names == ["plane[0]", "sphere[0]"]  # the solver's order, the names of /colliders
        assert np.allclose(poses[1], poses_at(paths, frame / 90.0)[0], atol=1e-12)
        assert np.array_equal(poses[0], np.eye(3).ravel().tolist() + [0, 0, 0])  # the still plane
    r, b = poses[1, :9].reshape(3, 3), poses[1, 9:]
    assert np.allclose(r @ [0.5, 0.5, 0.5] + b, [0.8, 0.5, 0.6])  # about its own origin: moved by the offset
    log.verify()


def test_a_still_scene_has_no_pose_topic(tmp_path, make_scene):
    log = _log(tmp_path, make_scene(sphere=[{"origin": [0.5, 0.5, 0.5], "radius": 0.2, "friction": 0.3}]), 3)
    assert not log.colliders_move and log.collider_poses(1) is None
    assert TOPIC_POSES not in log._channels.values()
