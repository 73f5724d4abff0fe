"""`clothsim export`: each format read back with its consumer's own library (pxr, Blender's bpy, a plain OBJ
parser, a PLY reader written from the header, foxglove_schemas_protobuf) and compared with the log.

The golden sphere and plane logs (16x16, 75 frames, schema version 1) are the inputs, so the export of an old
log is tested too."""
from __future__ import annotations

import os

import numpy as np
import pytest

from pipeline.stages.export import export_log
from schemas.log import open_log

OBJ_TOLERANCE = 5e-7 + 1e-6 * 2 ** -23  # 6 decimals: half a unit in the last place, plus float32 rounding


@pytest.fixture(scope="module")
def sphere(golden_dir):
    return open_log(golden_dir / "sphere.mcap")


@pytest.fixture(scope="module")
def exported(sphere, tmp_path_factory):
    """format -> the path of the whole sphere log exported (in this process, by the stage)."""
    out = tmp_path_factory.mktemp("export")
    paths = {"obj": out / "obj", "ply": out / "ply", "foxglove": out / "sphere.foxglove.mcap"}
    if _has_pxr():
        paths["usd"] = out / "sphere.usdc"
    for fmt, path in paths.items():
        export_log(sphere, fmt, path, range(sphere.frame_count), quiet=True)
    return paths


def _has_pxr() -> bool:
    try:
        import pxr  # noqa: F401
        return True
    except ImportError:
        return False


needs_pxr = pytest.mark.skipif(not _has_pxr(), reason="usd-core (the `usd` extra, which `make test` installs)")


# --- USD --------------------------------------------------------------------------------------------------

@needs_pxr
def test_usd_has_one_time_sample_per_frame_and_the_last_is_the_logs(exported, sphere):
    from pxr import Usd, UsdGeom
    stage = Usd.Stage.Open(str(exported["usd"]))
    mesh = UsdGeom.Mesh(stage.GetPrimAtPath("/World/Cloth"))
    assert mesh.GetPointsAttr().GetTimeSamples() == list(range(sphere.frame_count))
    assert mesh.GetNormalsAttr().GetTimeSamples() == list(range(sphere.frame_count))
    last = sphere.frame_count - 1
    points = np.array(mesh.GetPointsAttr().Get(Usd.TimeCode(last)), dtype=np.float32)
    assert points.dtype == np.float32 and np.array_equal(points, sphere.frame(last).positions)
    assert np.array_equal(np.array(mesh.GetNormalsAttr().Get(Usd.TimeCode(37))), sphere.frame(37).normals)


@needs_pxr
def test_usd_stage_is_y_up_metres_at_the_logs_frame_rate(exported, sphere):
    from pxr import Usd, UsdGeom
    stage = Usd.Stage.Open(str(exported["usd"]))
    assert UsdGeom.GetStageUpAxis(stage) == UsdGeom.Tokens.y and UsdGeom.GetStageMetersPerUnit(stage) == 1.0
    assert stage.GetTimeCodesPerSecond() == stage.GetFramesPerSecond() == sphere.frames_per_sec
    assert (stage.GetStartTimeCode(), stage.GetEndTimeCode()) == (0, sphere.frame_count - 1)
    assert stage.GetDefaultPrim().GetPath() == "/World"


@needs_pxr
def test_usd_faces_and_uvs_are_the_topology(exported, sphere):
    from pxr import Usd, UsdGeom
    stage = Usd.Stage.Open(str(exported["usd"]))  # held: a prim is valid only while its stage lives
    mesh = UsdGeom.Mesh(stage.GetPrimAtPath("/World/Cloth"))
    assert np.array_equal(np.array(mesh.GetFaceVertexIndicesAttr().Get()), sphere.topology.triangles.ravel())
    assert set(mesh.GetFaceVertexCountsAttr().Get()) == {3}
    st = UsdGeom.PrimvarsAPI(mesh).GetPrimvar("st")
    assert st.GetInterpolation() == UsdGeom.Tokens.vertex
    assert np.array_equal(np.array(st.Get(), dtype=np.float32), sphere.topology.uvs)


@needs_pxr
def test_usd_winding_faces_the_way_the_logged_normals_do(exported, sphere):
    """rightHanded orientation: the faces' cross products point along the logged vertex normals."""
    from pxr import Usd, UsdGeom
    stage = Usd.Stage.Open(str(exported["usd"]))  # held: a prim is valid only while its stage lives
    mesh = UsdGeom.Mesh(stage.GetPrimAtPath("/World/Cloth"))
    assert mesh.GetOrientationAttr().Get() == UsdGeom.Tokens.rightHanded
    p, n, t = sphere.frame(20).positions, sphere.frame(20).normals, sphere.topology.triangles
    face = np.cross(p[t[:, 1]] - p[t[:, 0]], p[t[:, 2]] - p[t[:, 0]])
    assert (np.einsum("ij,ij->i", face, n[t].mean(axis=1)) > 0).all()


@needs_pxr
def test_usd_spheres_and_planes(exported, sphere, golden_dir, tmp_path):
    from pxr import Gf, Usd, UsdGeom
    stage = Usd.Stage.Open(str(exported["usd"]))
    assert stage.GetPrimAtPath("/World/Colliders").GetTypeName() == "Xform"  # untyped, Blender drops its axis turn
    ball, spec = UsdGeom.Sphere(stage.GetPrimAtPath("/World/Colliders/sphere_0")), sphere.scene["sphere"][0]
    assert ball.GetRadiusAttr().Get() == pytest.approx(spec["radius"])
    moved = ball.ComputeLocalToWorldTransform(Usd.TimeCode.Default()).Transform(Gf.Vec3d(0, 0, 0))
    assert np.allclose(moved, spec["origin"])
    plane_log = open_log(golden_dir / "plane.mcap")
    export_log(plane_log, "usd", tmp_path / "plane.usda", range(0, 75, 74), quiet=True)
    plane_stage = Usd.Stage.Open(str(tmp_path / "plane.usda"))
    quad = UsdGeom.Mesh(plane_stage.GetPrimAtPath("/World/Colliders/plane_0"))
    corners, spec = np.array(quad.GetPointsAttr().Get()), plane_log.scene["plane"][0]
    normal = np.cross(corners[1] - corners[0], corners[2] - corners[0])
    assert np.allclose(normal / np.linalg.norm(normal), spec["normal"], atol=1e-6)
    assert np.allclose((corners - spec["point"]) @ np.asarray(spec["normal"]), 0, atol=1e-6)
    assert np.ptp(corners, axis=0).max() >= 10.0  # large: the cloth (1 m) is well inside it


@needs_pxr
def test_usd_frames_step_keeps_log_frame_numbers(sphere, tmp_path):
    from pxr import Usd, UsdGeom
    export_log(sphere, "usd", tmp_path / "part.usda", range(10, 50, 20), quiet=True)
    assert (tmp_path / "part.usda").read_text().startswith("#usda")  # the suffix picks the text format
    stage = Usd.Stage.Open(str(tmp_path / "part.usda"))
    points = UsdGeom.Mesh(stage.GetPrimAtPath("/World/Cloth")).GetPointsAttr()
    assert points.GetTimeSamples() == [10, 30] and (stage.GetStartTimeCode(), stage.GetEndTimeCode()) == (10, 30)
    assert np.array_equal(np.array(points.Get(Usd.TimeCode(30)), np.float32), sphere.frame(30).positions)


def test_blender_imports_the_usd_and_frame_k_is_log_frame_k(exported, sphere):
    """Blender's own USD importer, where Blender's `bpy` module is installed (a 370 MB wheel; not a test
    dependency)."""
    bpy = pytest.importorskip("bpy", reason="Blender's bpy module is not installed (pip install bpy, Python 3.11)")
    if "usd" not in exported:
        pytest.skip("usd-core is not installed")
    bpy.ops.wm.read_factory_settings(use_empty=True)
    bpy.ops.wm.usd_import(filepath=str(exported["usd"]))
    scene = bpy.context.scene
    cloth = next(o for o in scene.objects if o.type == "MESH" and o.name.lower().startswith("cloth"))
    for k in (0, 40, sphere.frame_count - 1):
        scene.frame_set(k)
        evaluated = cloth.evaluated_get(bpy.context.evaluated_depsgraph_get())
        mesh = evaluated.to_mesh()
        local = np.empty(len(mesh.vertices) * 3, dtype=np.float32)
        mesh.vertices.foreach_get("co", local)
        evaluated.to_mesh_clear()
        assert np.allclose(local.reshape(-1, 3), sphere.frame(k).positions, atol=1e-6), k
    # the collider lands where the cloth's frame says it is (an untyped parent prim once left it unrotated)
    ball = next(o for o in scene.objects if o.name.startswith("sphere_0"))
    in_cloth_frame = cloth.matrix_world.inverted() @ ball.matrix_world.translation
    assert np.allclose(tuple(in_cloth_frame), sphere.scene["sphere"][0]["origin"], atol=1e-6)
    import mathutils
    assert np.allclose(tuple(cloth.matrix_world.to_3x3() @ mathutils.Vector((0, 1, 0))), (0, 0, 1), atol=1e-6)


# --- OBJ and PLY ------------------------------------------------------------------------------------------

def _read_obj(path):
    """A plain OBJ parser: v, vt, vn and f v/vt/vn lines."""
    v, vt, vn, f = [], [], [], []
    for line in path.read_text().splitlines():
        word, *rest = line.split() or [""]
        if word in ("v", "vt", "vn"):
            {"v": v, "vt": vt, "vn": vn}[word].append([float(x) for x in rest])
        elif word == "f":
            f.append([[int(i) for i in corner.split("/")] for corner in rest])
    return np.array(v), np.array(vt), np.array(vn), np.array(f)


def test_obj_files_read_back_as_the_log(exported, sphere):
    folder = exported["obj"]
    assert sorted(p.name for p in folder.iterdir()) == ["cloth.mtl"] + [f"frame_{i:05d}.obj" for i in range(75)]
    for k in (0, 41, 74):
        v, vt, vn, f = _read_obj(folder / f"frame_{k:05d}.obj")
        frame = sphere.frame(k)
        assert np.abs(v - frame.positions).max() <= OBJ_TOLERANCE
        assert np.abs(vn - frame.normals).max() <= OBJ_TOLERANCE
        assert np.abs(vt - sphere.topology.uvs).max() <= OBJ_TOLERANCE
        assert (f[:, :, 0] == f[:, :, 1]).all() and (f[:, :, 0] == f[:, :, 2]).all()
        assert np.array_equal(f[:, :, 0] - 1, sphere.topology.triangles)
    assert "mtllib cloth.mtl" in (folder / "frame_00000.obj").read_text()
    assert "newmtl cloth" in (folder / "cloth.mtl").read_text()


def test_obj_numbers_are_what_python_would_print(exported, sphere):
    """numpy's formatting, byte for byte the same as '%.6f' (negative zero printed without its sign)."""
    expected = "".join("v %.6f %.6f %.6f\n" % tuple(r) for r in sphere.frame(74).positions.tolist())
    text = (exported["obj"] / "frame_00074.obj").read_text()
    assert "".join(line + "\n" for line in text.splitlines() if line.startswith("v ")) == \
        expected.replace("-0.000000", "0.000000")


def _read_ply(path):
    data = path.read_bytes()
    head, body = data.split(b"end_header\n", 1)
    lines = head.decode().splitlines()
    assert lines[:2] == ["ply", "format binary_little_endian 1.0"]
    n = int(next(x for x in lines if x.startswith("element vertex")).split()[-1])
    m = int(next(x for x in lines if x.startswith("element face")).split()[-1])
    names = [x.split()[-1] for x in lines if x.startswith("property float")]
    vertices = np.frombuffer(body, dtype=[(name, "<f4") for name in names], count=n)
    faces = np.frombuffer(body, dtype=[("k", "u1"), ("i", "<i4", 3)], count=m, offset=n * 4 * len(names))
    assert len(body) == n * 4 * len(names) + m * 13
    return vertices, faces


def test_ply_files_read_back_as_the_log(exported, sphere):
    vertices, faces = _read_ply(exported["ply"] / "frame_00074.ply")
    frame = sphere.frame(74)
    assert np.array_equal(np.column_stack([vertices["x"], vertices["y"], vertices["z"]]), frame.positions)
    assert np.array_equal(np.column_stack([vertices["nx"], vertices["ny"], vertices["nz"]]), frame.normals)
    assert np.array_equal(np.column_stack([vertices["s"], vertices["t"]]), sphere.topology.uvs)
    assert (faces["k"] == 3).all() and np.array_equal(faces["i"], sphere.topology.triangles)


# --- Foxglove ---------------------------------------------------------------------------------------------

def _foxglove_messages(path):
    from mcap.reader import make_reader
    with open(path, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        return summary, [(c.topic, m.log_time, m.data) for _, c, m in reader.iter_messages(log_time_order=True)]


def test_foxglove_triangle_lists_are_the_logs_frames(exported, sphere):
    fg = pytest.importorskip("foxglove_schemas_protobuf.SceneUpdate_pb2", reason="foxglove-schemas-protobuf")
    summary, messages = _foxglove_messages(exported["foxglove"])
    schemas = {c.topic: summary.schemas[c.schema_id].name for c in summary.channels.values()}
    assert schemas["/cloth/mesh"] == "foxglove.SceneUpdate" and schemas["/tf"] == "foxglove.FrameTransform"
    meshes = [(t, d) for topic, t, d in messages if topic == "/cloth/mesh"]
    assert [t for t, _ in meshes] == sphere.frame_times
    for k, (t, data) in enumerate(meshes):
        update = fg.SceneUpdate.FromString(data)
        (entity,) = update.entities
        (triangles,) = entity.triangles
        assert entity.frame_id == "cloth" and entity.timestamp.ToNanoseconds() == t
        points = np.array([(p.x, p.y, p.z) for p in triangles.points])
        assert np.array_equal(points, sphere.frame(k).positions.astype(np.float64)), k
        assert np.array_equal(np.array(triangles.indices).reshape(-1, 3), sphere.topology.triangles)
        assert triangles.color.a == 1.0


def test_foxglove_frames_colliders_and_stats(exported, sphere):
    pytest.importorskip("foxglove_schemas_protobuf", reason="foxglove-schemas-protobuf")
    from foxglove_schemas_protobuf.FrameTransform_pb2 import FrameTransform
    from foxglove_schemas_protobuf.SceneUpdate_pb2 import SceneUpdate

    from schemas.messages import SolverStats
    _, messages = _foxglove_messages(exported["foxglove"])
    (tf,) = [FrameTransform.FromString(d) for topic, _, d in messages if topic == "/tf"]
    assert (tf.parent_frame_id, tf.child_frame_id) == ("world", "cloth")
    q = np.array([tf.rotation.x, tf.rotation.y, tf.rotation.z, tf.rotation.w])
    x, y, z, w = q
    rotation = np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                         [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                         [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])
    assert np.allclose(rotation @ [0, 1, 0], [0, 0, 1])  # the cloth's up is Foxglove's up
    (colliders,) = [SceneUpdate.FromString(d) for topic, _, d in messages if topic == "/scene/colliders"]
    (ball,) = colliders.entities[0].spheres
    spec = sphere.scene["sphere"][0]
    assert ball.size.x == pytest.approx(2 * spec["radius"])
    assert [ball.pose.position.x, ball.pose.position.y, ball.pose.position.z] == pytest.approx(spec["origin"])
    stats = [SolverStats.FromString(d) for topic, _, d in messages if topic == "/solver/stats"]
    assert [s.kinetic_energy for s in stats] == [sphere.stats(i)["kinetic_energy"] for i in range(75)]


def test_foxglove_export_passes_pymcap_doctor(exported):
    import shutil
    import subprocess
    import sys
    from pathlib import Path
    pytest.importorskip("pymcap_cli", reason="pymcap-cli (the test extra)")
    exe = Path(sys.executable).with_name("pymcap-cli")
    result = subprocess.run([str(exe) if exe.exists() else shutil.which("pymcap-cli"), "doctor",
                             str(exported["foxglove"])], capture_output=True, text=True, timeout=120)
    assert result.returncode == 0 and "passed MCAP doctor" in " ".join(result.stdout.split()), result.stdout


# --- the command ------------------------------------------------------------------------------------------

def test_the_command_writes_beside_the_log_and_says_what(golden_dir, tmp_path, run_cli):
    log = tmp_path / "sphere.mcap"
    log.write_bytes((golden_dir / "sphere.mcap").read_bytes())
    result = run_cli("export", str(log), "--format", "ply", "--frames", "::10")
    assert result.returncode == 0, result.stderr
    assert sorted(p.name for p in (tmp_path / "sphere_ply").iterdir()) == [f"frame_{i:05d}.ply" for i in
                                                                          range(0, 75, 10)]
    assert result.stdout.startswith(f"{tmp_path / 'sphere_ply'}: 8 ply frames (frames 0..70 every 10)")


def test_an_existing_export_is_kept_without_force(golden_dir, tmp_path, run_cli):
    out = tmp_path / "mesh.foxglove.mcap"
    out.write_bytes(b"earlier")
    args = ["export", str(golden_dir / "sphere.mcap"), "--format", "foxglove", "--out", str(out), "--quiet"]
    refused = run_cli(*args)
    assert refused.returncode == 2 and "already exists (use --force" in refused.stderr
    assert out.read_bytes() == b"earlier"
    assert run_cli(*args, "--force").returncode == 0 and out.read_bytes().startswith(b"\x89MCAP")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["mesh.foxglove.mcap"]  # no temporary left


def test_force_never_empties_a_folder_that_is_not_an_export(golden_dir, tmp_path, run_cli):
    (tmp_path / "notes.txt").write_text("mine")
    result = run_cli("export", str(golden_dir / "sphere.mcap"), "--format", "obj", "--out", str(tmp_path),
                     "--force", "--quiet")
    assert result.returncode == 2 and "not an export's (notes.txt" in result.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["notes.txt"]


@pytest.mark.parametrize("case", ["unknown-format", "damaged", "foreign", "unwritable", "bad-frames", "usd-suffix"])
def test_bad_input_is_one_line_and_nothing_is_written(case, golden_dir, tmp_path, run_cli):
    log, fmt, out = golden_dir / "sphere.mcap", "ply", tmp_path / "out"
    if case == "unknown-format":
        fmt = "fbx"
    elif case == "usd-suffix":
        fmt = "usd"  # and out has no .usdc/.usda/.usd
    elif case == "damaged":
        data = bytearray(log.read_bytes())
        rng = np.random.default_rng(5)
        for i in rng.integers(len(data) // 2, len(data) - 400, 64):
            data[i] ^= 0xFF
        log = tmp_path / "damaged.mcap"
        log.write_bytes(bytes(data))
    elif case == "foreign":
        log = tmp_path / "notes.mcap"
        log.write_text("not a log\n")
    elif case == "unwritable":
        (tmp_path / "file").write_text("x")
        out = tmp_path / "file" / "out"  # a folder under a file: no user can write there
    args = ["export", str(log), "--format", fmt, "--out", str(out), "--quiet"]
    result = run_cli(*args, *(["--frames", "80:90"] if case == "bad-frames" else []))
    lines = result.stderr.strip().splitlines()
    expected = 1 if case == "unwritable" else 2  # the machine's refusal, or the user's input
    assert result.returncode == expected and len(lines) == 1 and lines[0].startswith("clothsim export: error: "), \
        result.stderr
    assert not out.exists() and not [p for p in tmp_path.iterdir() if p.name.startswith(".")]


def test_usd_without_pxr_says_how_to_get_it(golden_dir, tmp_path, run_cli):
    fake = tmp_path / "site" / "pxr"
    fake.mkdir(parents=True)
    (fake / "__init__.py").write_text("raise ImportError('usd-core is not installed')\n")
    env = {"PYTHONPATH": os.pathsep.join([str(tmp_path / "site"), os.environ.get("PYTHONPATH", "")])}
    result = run_cli("export", str(golden_dir / "sphere.mcap"), "--format", "usd", "--out",
                     str(tmp_path / "x.usdc"), env=env)
    assert result.returncode == 2 and not (tmp_path / "x.usdc").exists()
    assert result.stderr == ("clothsim export: error: --format usd needs Pixar's usd-core: "
                             "pip install 'clothsim[usd]' (or pip install usd-core)\n")
