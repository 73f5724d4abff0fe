"""A moving scene in every stage (issue 23): info says what moves, replay animates the colliders on the
timeline, render draws them where they are, USD time-samples their transforms, Foxglove sends their frame
transforms. One small log of a sphere moving and turning over a still plane, made once."""
from __future__ import annotations

import numpy as np
import pytest

from pipeline.stages.collider_motion import pose_matrix, quaternion
from pipeline.stages.export import export_log
from pipeline.stages.simulate import run_to_log
from schemas.log import LogWriter, open_log

FRAMES = 19
MOTION = {"keyframes": [{"t": 0.0}, {"t": 0.2, "offset": [0.4, 0.1, 0.0], "rotation": [0, 0, -60]}]}


@pytest.fixture(scope="module")
def moving_log(make_scene, tmp_path_factory):
    scene = make_scene(cloth={"num_width_points": 6, "num_height_points": 6},
                       sphere=[{"origin": [0.5, 0.6, 0.5], "radius": 0.2, "friction": 0.5, "motion": MOTION}],
                       plane=[{"point": [0, 0.1, 0], "normal": [0, 1, 0], "friction": 0.5}],
                       simulation={"wind": {"velocity": [0, 0, 2], "drag": 0.5}})
    path = tmp_path_factory.mktemp("moving") / "moving.mcap"
    with open(path, "wb") as stream:
        run_to_log(scene, "<test>", FRAMES, LogWriter(stream))
    return open_log(path)


def _centre(log, index: int) -> np.ndarray:
    names, poses = log.collider_poses(index)
    m = pose_matrix(poses[names.index("sphere[0]")])
    return m[:3, :3] @ log.scene["sphere"][0]["origin"] + m[:3, 3]


def test_info_says_what_moves(moving_log, run_cli):
    out = run_cli("info", str(moving_log.path)).stdout
    assert "moves     sphere[0]: 2 keyframes over 0..0.2 s, to offset [0.4, 0.1, 0] m, rotation [0, 0, -60] deg" in out
    assert "moves     wind: 2 m/s along [0, 0, 1], drag 0.5" in out
    assert np.allclose(_centre(moving_log, FRAMES - 1), [0.9, 0.7, 0.5])


def test_quaternion_round_trips_rotations():
    rng = np.random.default_rng(5)
    for _ in range(50):
        q = rng.normal(size=4)
        q /= np.linalg.norm(q)
        x, y, z, w = q
        r = np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                      [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                      [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])
        got = np.array(quaternion(r))
        assert np.allclose(got, q) or np.allclose(got, -q)


def test_replay_animates_the_moving_sphere(moving_log, tmp_path):
    from tests.pipeline.test_replay import Recording, replay
    rrd = tmp_path / "moving.rrd"
    assert replay(moving_log.path, "--save", rrd)[0] == 0
    recording = Recording(rrd)
    assert "/world/moving/sphere_0" in recording.entities and "/world/planes" in recording.entities
    frames, _, translations = recording.temporal("/world/moving/sphere_0", "Transform3D:translation")
    assert frames == list(range(FRAMES))
    names, poses = moving_log.collider_poses(FRAMES - 1)
    assert np.allclose(translations[-1], poses[names.index("sphere[0]"), 9:], atol=1e-6)


@pytest.mark.gl
def test_render_draws_the_sphere_where_it_is(moving_log, tmp_path):
    from render.camera import reference_camera
    from render.context import RenderContextError, create_context
    try:
        create_context().release()
    except RenderContextError as exc:
        pytest.skip(f"no EGL OpenGL here: {exc}")
    from render.renderer import Renderer
    from tests.pipeline.test_render_stage import clothsim_render, png
    last = FRAMES - 1
    assert clothsim_render(moving_log.path, "--shader", "normal", "--frames", str(last), "--size", "96x72",
                           "--out", tmp_path, "--quiet") == 0
    frame, log = moving_log.frame(last), moving_log
    renderer = Renderer(96, 72, msaa=4)
    renderer.set_cloth(log.topology.num_width_points, log.topology.num_height_points, log.topology.triangles,
                       log.topology.uvs)
    renderer.set_objects([(s["origin"], s["radius"]) for s in log.scene["sphere"]],
                         [(p["point"], p["normal"]) for p in log.scene["plane"]])
    camera = reference_camera(log.frame(last).positions, 1.0)
    still = renderer.render(frame.positions, frame.normals, "normal", camera)
    names, poses = log.collider_poses(last)
    renderer.pose_objects([pose_matrix(poses[names.index("sphere[0]")])], [None])
    moved = renderer.render(frame.positions, frame.normals, "normal", camera)
    rendered = png(tmp_path / f"frame_{last:05d}.png")
    assert np.array_equal(rendered, moved) and not np.array_equal(rendered, still)


def test_usd_has_a_transform_sample_per_frame(moving_log, tmp_path):
    pxr = pytest.importorskip("pxr")
    from pxr import Usd, UsdGeom
    path = tmp_path / "moving.usda"
    export_log(moving_log, "usd", path, range(moving_log.frame_count), quiet=True)
    stage = Usd.Stage.Open(str(path))
    prim = stage.GetPrimAtPath("/World/Colliders/sphere_0")
    (op,) = [o for o in UsdGeom.Xformable(prim).GetOrderedXformOps() if o.GetOpName() == "xformOp:transform:motion"]
    assert op.GetTimeSamples() == list(map(float, range(FRAMES)))
    for index in (0, 7, FRAMES - 1):
        world = UsdGeom.Xformable(prim).ComputeLocalToWorldTransform(Usd.TimeCode(index))
        assert np.allclose(list(world.Transform(pxr.Gf.Vec3d(0, 0, 0))), _centre(moving_log, index), atol=1e-9)
    plane = UsdGeom.Xformable(stage.GetPrimAtPath("/World/Colliders/plane_0"))
    assert not any(o.GetOpName() == "xformOp:transform:motion" for o in plane.GetOrderedXformOps())


def test_foxglove_sends_the_spheres_frame_transform_every_frame(moving_log, tmp_path):
    pytest.importorskip("foxglove_schemas_protobuf", reason="foxglove-schemas-protobuf")
    from foxglove_schemas_protobuf.FrameTransform_pb2 import FrameTransform
    from foxglove_schemas_protobuf.SceneUpdate_pb2 import SceneUpdate
    from tests.pipeline.test_export import _foxglove_messages
    path = tmp_path / "moving.foxglove.mcap"
    export_log(moving_log, "foxglove", path, range(moving_log.frame_count), quiet=True)
    _, messages = _foxglove_messages(path)
    transforms = [FrameTransform.FromString(d) for topic, _, d in messages if topic == "/tf"]
    moving = [t for t in transforms if t.child_frame_id == "sphere_0"]
    assert len(moving) == FRAMES and all(t.parent_frame_id == "cloth" for t in moving)
    last = moving[-1]
    names, poses = moving_log.collider_poses(FRAMES - 1)
    expected = poses[names.index("sphere[0]"), 9:].tolist()
    assert [last.translation.x, last.translation.y, last.translation.z] == pytest.approx(expected)
    (colliders,) = [SceneUpdate.FromString(d) for topic, _, d in messages if topic == "/scene/colliders"]
    frames = {e.id: e.frame_id for e in colliders.entities}
    assert frames == {"sphere_0": "sphere_0", "plane_0": "cloth"}


def test_a_moving_mesh_is_animated_in_replay_usd_and_foxglove(repo, tmp_path):
    """The table of scenes/table.json turning about its column: its pose per frame reaches each stage."""
    import json

    from schemas.scene import load_scene
    from tests.pipeline.test_replay import Recording, replay
    raw = json.loads((repo / "scenes" / "table.json").read_text())
    raw["mesh"][0]["file"] = str(repo / "scenes" / "models" / "table.obj")
    raw["mesh"][0]["motion"] = {"keyframes": [{"t": 0.0}, {"t": 0.1, "rotation": [0, 30, 0]}]}
    raw["cloth"].update(num_width_points=6, num_height_points=6)
    path = tmp_path / "turning.json"
    path.write_text(json.dumps(raw))
    scene, _ = load_scene(path)
    with open(tmp_path / "turning.mcap", "wb") as stream:
        run_to_log(scene, str(path), 10, LogWriter(stream))
    log = open_log(tmp_path / "turning.mcap")
    names, poses = log.collider_poses(9)
    assert names == ["plane[0]", "mesh[0]"]
    turned = pose_matrix(poses[1])
    assert np.allclose(turned[:3, :3] @ [1, 0, 0], [np.cos(np.radians(30)), 0, -np.sin(np.radians(30))])
    assert np.allclose(turned[:3, :3] @ [0.5, 0, 0.5] + turned[:3, 3], [0.5, 0, 0.5])  # about its own origin
    assert replay(log.path, "--save", tmp_path / "turning.rrd")[0] == 0
    frames, _, _ = Recording(tmp_path / "turning.rrd").temporal("/world/moving/mesh_0", "Transform3D:quaternion")
    assert frames == list(range(10))
    pytest.importorskip("pxr")
    from pxr import Usd, UsdGeom
    export_log(log, "usd", tmp_path / "turning.usda", range(10), quiet=True)
    stage = Usd.Stage.Open(str(tmp_path / "turning.usda"))  # held: a prim of a dropped stage is invalid
    prim = stage.GetPrimAtPath("/World/Colliders/mesh_0")
    (op,) = [o for o in UsdGeom.Xformable(prim).GetOrderedXformOps() if o.GetOpName() == "xformOp:transform:motion"]
    assert op.GetTimeSamples() == list(map(float, range(10)))


def test_still_motion_and_no_drag_compare_equal_to_none_at_tolerance_0(tmp_path, run_cli):
    """`clothsim compare --tolerance 0`: the sphere scene with a still motion on its sphere, a still pin path
    and a wind of drag 0 is the sphere scene, frame for frame."""
    still = '{"keyframes": [{"t": 0, "offset": [0, 0, 0], "rotation": [0, 0, 0]}, {"t": 2}]}'
    small = ["cloth.num_width_points=12", "cloth.num_height_points=12", "cloth.pinned=[[0,0]]"]
    moving = small + [f"sphere.motion={still}", f'cloth.pin_motion=[{still}]',
                      'simulation.wind={"velocity": [0, 0, 5], "drag": 0}']
    for name, overrides in (("none", small), ("zero", moving)):
        result = run_cli("simulate", "sphere", "--frames", "60", "--out", str(tmp_path / f"{name}.mcap"),
                         *[a for o in overrides for a in ("--set", o)])
        assert result.returncode == 0, result.stderr
    result = run_cli("compare", str(tmp_path / "none.mcap"), str(tmp_path / "zero.mcap"), "--tolerance", "0")
    assert result.returncode == 0, result.stdout + result.stderr
