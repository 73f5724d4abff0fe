"""Mesh colliders through every stage: the scene key and its bad inputs, the log's /colliders, info, replay and
render."""
from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest
import trimesh

from schemas.log import open_log
from schemas.meshes import MAX_TRIANGLES

REPO = Path(__file__).resolve().parents[2]
TABLE = REPO / "scenes" / "models" / "table.obj"
QUAD = np.array([[-0.5, 0.0, -0.5], [0.5, 0.0, -0.5], [0.5, 0.0, 0.5], [-0.5, 0.0, 0.5]])
SMALL = ["cloth.num_width_points=12", "cloth.num_height_points=12"]


def write_scene(folder: Path, meshes: list) -> Path:
    scene = json.loads((REPO / "scenes" / "table.json").read_text())
    scene["mesh"] = meshes
    path = folder / "scene.json"
    path.write_text(json.dumps(scene))
    return path


@pytest.fixture(scope="module")
def mesh_log(tmp_path_factory, run_cli):
    """A 12 x 12 cloth over the table (by absolute path) and a quad (by a path relative to the scene), the
    quad scaled, turned and moved."""
    folder = tmp_path_factory.mktemp("meshes")
    trimesh.Trimesh(QUAD, [[0, 3, 2], [0, 2, 1]], process=False).export(folder / "quad.ply")
    scene = write_scene(folder, [{"file": str(TABLE), "origin": [0.5, 0.0, 0.5], "friction": 0.4},
                                 {"file": "quad.ply", "scale": [2, 1, 3], "rotation": [0, 90, 0],
                                  "origin": [0.5, 0.2, 0.5], "friction": 0.1}])
    log = folder / "scene.mcap"
    result = run_cli("simulate", str(scene), "--frames", "40", "--out", str(log), "--quiet",
                     *[a for o in SMALL for a in ("--set", o)])
    assert result.returncode == 0, result.stderr
    return log


def test_the_log_holds_every_collider_once_in_world_space(mesh_log):
    log = open_log(mesh_log)
    assert log.schema_version >= 3  # 3 brought /colliders; 4 (issue 23) keeps it
    assert [c.name for c in log.colliders] == ["plane[0]", "mesh[0]", "mesh[1]"]  # the solver's order
    table, quad = log.colliders[1], log.colliders[2]
    source = trimesh.load(TABLE, force="mesh", process=False)
    assert table.num_triangles == len(source.faces) and table.closed and not quad.closed
    np.testing.assert_allclose(table.vertices, np.asarray(source.vertices) + [0.5, 0, 0.5], atol=1e-6)
    # scale [2, 1, 3], then 90 degrees about y, (x, y, z) -> (z, y, -x), then the origin
    scaled = QUAD * [2, 1, 3]
    expected = np.column_stack([scaled[:, 2], scaled[:, 1], -scaled[:, 0]]) + [0.5, 0.2, 0.5]
    np.testing.assert_allclose(quad.vertices, expected, atol=1e-6)
    assert quad.file == "quad.ply" and quad.friction == pytest.approx(0.1)


def test_the_cloth_rests_on_the_mesh(mesh_log):
    log = open_log(mesh_log)
    last = log.frame(log.frame_count - 1).positions
    assert last[:, 1].min() > 0.2  # held by the quad at y = 0.2 (it covers the cloth's whole square)
    assert sum(log.stats(i)["object_contacts"] for i in range(log.frame_count)) > 0


def test_info_lists_the_meshes_with_their_triangles(mesh_log, run_cli):
    result = run_cli("info", str(mesh_log), "--json")
    meshes = json.loads(result.stdout)["meshes"]
    assert [(m["name"], m["triangles"], m["closed"]) for m in meshes] == [("mesh[0]", 544, True),
                                                                          ("mesh[1]", 2, False)]
    text = run_cli("info", str(mesh_log)).stdout
    assert "1 plane(s), 2 mesh(es)" in text and "table.obj: 544 triangles" in text


def test_replay_draws_each_mesh_grey(mesh_log, tmp_path):
    from rerun.chunk import RrdReader
    from pipeline.cli.main import main
    from pipeline.stages.rerun_entities import COLLIDER_COLOR
    rrd = tmp_path / "scene.rrd"
    assert main(["replay", str(mesh_log), "--save", str(rrd), "--quiet"]) == 0
    found = {}
    for chunk in RrdReader(rrd).stream():
        if chunk.entity_path.startswith("/world/meshes/") and chunk.is_static:
            batch = chunk.to_record_batch()
            found[chunk.entity_path] = {n: batch.column(n)[0] for n in batch.schema.names if ":" in n}
    assert set(found) == {"/world/meshes/mesh_0", "/world/meshes/mesh_1"}
    table = found["/world/meshes/mesh_0"]
    assert len(table["Mesh3D:triangle_indices"].values) == 544
    rgba = int(table["Mesh3D:albedo_factor"].values[0].as_py())
    assert (rgba >> 24, (rgba >> 16) & 255, (rgba >> 8) & 255) == COLLIDER_COLOR  # grey: the cloth stands out


@pytest.mark.gl
def test_colliders_keep_their_own_material_whatever_the_cloths_shader(mesh_log, tmp_path):
    from PIL import Image
    from pipeline.cli.main import main
    out = tmp_path / "r"
    assert main(["render", str(mesh_log), "--shader", "normal,texture", "--frames", "0", "--size", "160x120",
                 "--fit", "--camera-phi", "30", "--out", str(out), "--quiet"]) == 0
    normal, texture = (np.asarray(Image.open(out / s / "frame_00000.png").convert("RGB"), dtype=int)
                       for s in ("normal", "texture"))
    # frame 0: the flat cloth at y = 1 over the table; below the cloth in the picture are only colliders
    same = np.all(normal == texture, axis=-1)
    background = np.all(normal == [64, 64, 64], axis=-1)
    colliders = same & ~background
    assert colliders.sum() > 500  # the table and floor are drawn, the same in both
    assert (~same).sum() > 500  # while the cloth differs between the shaders
    grey = normal[colliders]
    assert np.abs(grey - grey.mean(axis=1, keepdims=True)).max() <= 12  # a neutral grey, not the cloth's colours


@pytest.mark.parametrize("make, message", [
    (lambda d: "missing.obj", "mesh[0].file: missing.obj: no such file"),
    (lambda d: (d / "empty.obj").write_text("v 0 0 0\n") and "empty.obj", "empty.obj: has no triangles"),
    (lambda d: (d / "nan.obj").write_text("v 0 0 nan\nv 1 0 0\nv 0 1 0\nf 1 2 3\n") and "nan.obj",
     "nan.obj: vertex 0 is not finite"),
    (lambda d: (d / "index.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 7\n") and "index.obj",
     "index.obj: a face indexes a vertex the file does not have"),
    (lambda d: (d / "garbage.ply").write_bytes(b"ply\nformat nonsense\n\x00\x01") and "garbage.ply",
     "mesh[0].file: garbage.ply: "),
    (lambda d: (d / "mesh.txt").write_text("x") and "mesh.txt", "unknown mesh format '.txt'"),
    (lambda d: (d / "far.obj").write_text("v 0 0 0\nv 1e300 0 0\nv 0 1e300 0\nf 1 2 3\n") and "far.obj",
     "far.obj: placed by its scale, rotation and origin, vertex 1 is at [1e+300, 0.0, 0.0], beyond 1e+06 m"),
    (lambda d: (d / "flat.obj").write_text("v 0 0 0\nv 1 0 0\nv 2 0 0\nf 1 2 3\nf 1 1 2\n") and "flat.obj",
     "flat.obj: has no triangle of non-zero area (2, each a line or a point)"),
    (lambda d: (d / "broken.usda").write_text("#usda 1.0\n( not valid\n") and "broken.usda",
     "broken.usda: cannot read as USD: "),
    (lambda d: (d / "cut.stl").write_bytes(bytes(80) + (1000).to_bytes(4, "little") + bytes(50)) and "cut.stl",
     "cut.stl: a binary STL whose header gives 1000 triangles (50084 bytes), but the file has 134 bytes"),
])
def test_a_bad_mesh_is_one_line_naming_scene_key_and_file(tmp_path, run_cli, make, message):
    if message.startswith("broken.usda"):
        pytest.importorskip("pxr", reason="usd-core, the usd extra")
    name = make(tmp_path)
    scene = write_scene(tmp_path, [{"file": name, "friction": 0.3}])
    out = tmp_path / "out.mcap"
    result = run_cli("simulate", str(scene), "--frames", "2", "--out", str(out))
    assert result.returncode == 2, result.stderr
    assert result.stderr.count("\n") == 1 and "Traceback" not in result.stderr
    assert str(scene) in result.stderr and message in result.stderr
    assert not out.exists()


def test_more_triangles_than_the_limit_is_refused():
    from schemas.meshes import MeshFileError, check_arrays
    vertices = np.zeros((3, 3))
    with pytest.raises(MeshFileError, match=f"has 4 triangles, more than the limit of 3"):
        check_arrays(vertices, np.zeros((4, 3), dtype=np.int64), limit=3)
    assert MAX_TRIANGLES >= 300_000  # the bench's largest mesh loads


def test_set_reaches_a_mesh_entry_and_the_schema_names_the_key(tmp_path, run_cli):
    from schemas.scene import SceneError, load_scene
    scene, _ = load_scene("table", ["mesh[0].scale=2", "mesh[0].rotation=[0, 45, 0]"])
    assert scene["mesh"][0]["scale"] == 2 and scene["mesh"][0]["rotation"] == [0, 45, 0]
    assert scene["mesh"][0]["resolved_file"] == "scenes/models/table.obj"  # a built-in's: the same everywhere
    with pytest.raises(SceneError, match=r"table\.json, with mesh\[0\]\.scale=-1: mesh\[0\]\.scale"):
        load_scene("table", ["mesh[0].scale=-1"])
    with pytest.raises(SceneError, match=r"table\.json, with mesh\[0\]\.scale=1e300: mesh\[0\]\.file: .*beyond"):
        load_scene("table", ["mesh[0].friction=0.5", "mesh[0].scale=1e300"])  # the placement, not the file
    with pytest.raises(SceneError, match=r"mesh\[3\]: no such item \(there are 1\)"):
        load_scene("table", ["mesh[3].scale=2"])
    result = run_cli("simulate", "table", "--set", "mesh[0].file=nowhere.stl", "--frames", "2",
                     "--out", str(tmp_path / "x.mcap"))
    assert result.returncode == 2 and "with mesh[0].file=nowhere.stl: mesh[0].file: nowhere.stl: no such file" \
        in result.stderr


@pytest.mark.parametrize("fmt", ["usd", "obj", "ply", "foxglove"])
def test_every_export_holds_the_meshes(mesh_log, tmp_path, fmt):
    from pipeline.stages.export import export_log
    log = open_log(mesh_log)
    table, quad = (c for c in log.colliders if c.kind == "mesh")
    if fmt == "usd":
        pytest.importorskip("pxr", reason="usd-core, the usd extra")
        from pxr import Usd, UsdGeom
        export_log(log, "usd", tmp_path / "out.usda", range(0, 3), quiet=True)
        stage = Usd.Stage.Open(str(tmp_path / "out.usda"))
        for collider in (table, quad):
            prim = UsdGeom.Mesh(stage.GetPrimAtPath(f"/World/Colliders/mesh_{collider.index}"))
            assert np.array_equal(np.asarray(prim.GetPointsAttr().Get()), collider.vertices)
            assert np.array_equal(np.asarray(prim.GetFaceVertexIndicesAttr().Get()).reshape(-1, 3),
                                  collider.triangles)
        assert stage.GetPrimAtPath("/World/Colliders/mesh_0").GetAttribute("clothsim:file").Get() == str(TABLE)
    elif fmt in ("obj", "ply"):
        export_log(log, fmt, tmp_path / "out", range(0, 3), quiet=True)
        for collider in (table, quad):
            mesh = trimesh.load(tmp_path / "out" / f"mesh_{collider.index}.{fmt}", force="mesh", process=False)
            np.testing.assert_allclose(mesh.vertices, collider.vertices, atol=1e-6)
            assert np.array_equal(mesh.faces, collider.triangles)
        assert len(list((tmp_path / "out").glob("frame_*"))) == 3  # and the cloth's frames beside them
    else:
        from mcap.reader import make_reader

        from pipeline.stages.export.foxglove import SceneUpdate
        export_log(log, "foxglove", tmp_path / "out.foxglove.mcap", range(0, 3), quiet=True)
        with open(tmp_path / "out.foxglove.mcap", "rb") as f:
            (data,) = [m.data for _, _, m in make_reader(f).iter_messages(topics=["/scene/colliders"])]
        entities = {e.id: e for e in SceneUpdate.FromString(data).entities}
        assert set(entities) == {"plane_0", "mesh_0", "mesh_1"}
        (triangles,) = entities["mesh_0"].triangles
        points = np.array([(p.x, p.y, p.z) for p in triangles.points])
        assert len(points) == 3 * table.num_triangles
        np.testing.assert_allclose(points, table.vertices[table.triangles.ravel()], atol=1e-6)


@pytest.mark.slow
def test_clothsim_compare_finds_the_two_triangle_floor_equal_to_the_plane(tmp_path, run_cli):
    trimesh.Trimesh(QUAD * [4, 1, 4], [[0, 3, 2], [0, 2, 1]], process=False).export(tmp_path / "floor.stl")
    scene = json.loads((REPO / "scenes" / "plane.json").read_text())
    friction = scene.pop("plane")["friction"]
    scene["mesh"] = [{"file": "floor.stl", "friction": friction}]
    (tmp_path / "floor.json").write_text(json.dumps(scene))
    small = [a for o in ["cloth.num_width_points=16", "cloth.num_height_points=16"] for a in ("--set", o)]
    for name, source in (("plane", "plane"), ("floor", str(tmp_path / "floor.json"))):
        result = run_cli("simulate", source, "--duration", "3", "--out", str(tmp_path / f"{name}.mcap"), "--quiet",
                         *small)
        assert result.returncode == 0, result.stderr
    result = run_cli("compare", str(tmp_path / "plane.mcap"), str(tmp_path / "floor.mcap"), "--tolerance", "1e-5",
                     "--quiet")
    assert result.returncode == 0, result.stdout + result.stderr
    assert "mesh" in result.stdout and "plane" in result.stdout  # it names the scene keys that differ


def test_a_sweep_varies_a_mesh_key_and_ships_the_mesh_to_its_workers(tmp_path, run_cli):
    result = run_cli("sweep", "table", "--vary", "mesh[0].scale=0.9,1.1", "--frames", "30", "--frame", "29",
                     *[a for o in SMALL for a in ("--set", o)], "--no-render", "--workers", "2", "--out",
                     str(tmp_path), "--quiet")
    assert result.returncode == 0, result.stderr
    logs = sorted((tmp_path / "logs").glob("*.mcap"))
    assert len(logs) == 2
    tops = [open_log(p).colliders[1].vertices[:, 1].max() for p in logs]  # the table's top, scaled
    assert sorted(tops) == pytest.approx([0.55 * 0.9, 0.55 * 1.1], abs=1e-6)


def test_a_usd_mesh_loads_with_its_world_transform_and_polygons_as_triangles(tmp_path):
    pytest.importorskip("pxr", reason="usd-core, the usd extra")
    from pxr import Gf, Usd, UsdGeom

    from schemas.scene import SceneError, load_scene
    stage = Usd.Stage.CreateNew(str(tmp_path / "quad.usda"))
    UsdGeom.Xform.Define(stage, "/Root").AddTranslateOp().Set(Gf.Vec3d(0.0, 0.25, 0.0))
    quad = UsdGeom.Mesh.Define(stage, "/Root/Quad")
    quad.CreatePointsAttr([tuple(p) for p in QUAD])
    quad.CreateFaceVertexCountsAttr([4])
    quad.CreateFaceVertexIndicesAttr([0, 3, 2, 1])
    stage.Save()
    scene, _ = load_scene(write_scene(tmp_path, [{"file": "quad.usda", "friction": 0.2, "origin": [0.5, 0, 0.5]}]))
    from schemas.meshes import scene_meshes
    (vertices, triangles), = scene_meshes(scene)
    np.testing.assert_allclose(vertices, QUAD + [0.5, 0.25, 0.5])  # the prim's translate, then the origin
    assert triangles.tolist() == [[0, 3, 2], [0, 2, 1]]  # the quad as a fan
    with pytest.raises(SceneError, match=r"mesh\[0\]: Additional properties are not allowed \('colour'"):
        load_scene(write_scene(tmp_path, [{"file": "quad.usda", "friction": 0.2, "colour": "red"}]))


def test_the_run_names_the_grids_build_apart_from_its_solving_time(tmp_path, run_cli):
    result = run_cli("simulate", "table", "--frames", "3", "--out", str(tmp_path / "t.mcap"), "--quiet",
                     *[a for o in SMALL for a in ("--set", o)])
    assert result.returncode == 0, result.stderr
    assert re.search(r"x real time, .*after \d+\.\d\d s building the model and its mesh grids and \d+\.\d\d s "
                     r"loading the kernels\)", result.stdout), result.stdout


def test_a_cloth_started_inside_a_closed_box_is_named_when_the_run_diverges(tmp_path, run_cli):
    # the whole cloth inside a closed 3 m box: the box pushes every mass out to a wall and the run flies apart;
    # the message says why instead of asking for more substeps
    trimesh.creation.box(extents=[3, 3, 3]).export(tmp_path / "box.obj")
    scene = write_scene(tmp_path, [{"file": "box.obj", "origin": [0.5, 0.5, 0.5], "friction": 0.3}])
    result = run_cli("simulate", str(scene), "--duration", "1", "--out", str(tmp_path / "box.mcap"), "--quiet",
                     *[a for s in SMALL for a in ("--set", s)])
    assert result.returncode != 0
    assert "144 of 144 masses started inside mesh[0] (box.obj), a closed mesh" in result.stderr
    assert "Use more substeps" not in result.stderr


def test_started_inside_counts_masses_in_inside_cells_and_by_winding_number_near_the_surface(tmp_path):
    from pipeline.stages.simulate import started_inside
    from schemas.scene import load_scene
    from schemas.meshes import scene_meshes
    from sim import build_model, prepare_meshes
    trimesh.creation.icosphere(subdivisions=4, radius=0.3).export(tmp_path / "ball.obj")
    scene = write_scene(tmp_path, [{"file": "ball.obj", "origin": [0.5, 1.0, 0.5], "friction": 0.3}])
    loaded, _ = load_scene(str(scene), SMALL)
    model = build_model(loaded, None, prepare_meshes(loaded, scene_meshes(loaded)))
    # the flat 12 x 12 cloth at y = 1 cuts the ball through its centre: the masses within 0.3 m of it are inside
    expected = int((np.linalg.norm(model.rest_positions - [0.5, 1.0, 0.5], axis=1) < 0.3).sum())
    assert 0 < expected < model.num_masses
    assert started_inside(loaded, model) == f"{expected} of {model.num_masses} masses started inside mesh[0] (ball.obj)"
    collider = model.meshes[0]
    points = np.random.default_rng(5).uniform(0.15, 0.85, (400, 3)) + [0.0, 0.5, 0.0]
    inside = collider.inside(points)
    distance = np.linalg.norm(points - [0.5, 1.0, 0.5], axis=1)
    clear = np.abs(distance - 0.3) > 0.01  # the icosphere's faces lie up to 3 mm inside the sphere
    assert inside[clear].tolist() == (distance < 0.3)[clear].tolist()
    cells_only = collider.inside(points, budget=0)  # no winding numbers: only the cells wholly inside answer
    assert not (cells_only & ~inside).any() and (inside & ~cells_only).any()
    loaded["mesh"][0]["origin"] = [0.5, 2.0, 0.5]  # above the cloth: nothing inside
    model = build_model(loaded, None, prepare_meshes(loaded, scene_meshes(loaded)))
    assert started_inside(loaded, model) == ""
