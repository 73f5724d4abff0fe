"""USD: one .usdc (or .usda, by the suffix of --out) that Blender (File > Import > USD) and Houdini open animated.

  /World                  the default prim; the stage is y-up, in metres
  /World/Cloth            UsdGeom.Mesh: faces from the topology, `st` from its uvs, points, normals and extent
                          time-sampled, one sample per exported frame at time code k = log frame k
  /World/Colliders/...    each sphere a UsdGeom.Sphere, each plane a large quad (a UsdGeom.Mesh), each mesh
                          collider a UsdGeom.Mesh of its world-space triangles (mesh_0, ...); a moving one
                          has a transform op `xformOp:transform:motion` (first in its op order) with a time
                          sample per exported frame: the logged pose that takes its scene placement to the frame's

timeCodesPerSecond = framesPerSecond = the log's frame rate, so time code k plays at the log's sim_time.
pxr comes from the optional `usd` extra (usd-core); the rest of clothsim never imports it."""
from __future__ import annotations

import numpy as np

from pipeline.errors import UserError
from pipeline.stages.collider_motion import entity_name, frame_poses, moving_colliders
from pipeline.stages.export.geometry import plane_quad

SUFFIX = ".usdc"
SUFFIXES = (".usdc", ".usda", ".usd")  # .usd is binary too
CLOTH_COLOR = (0.8, 0.25, 0.2)
COLLIDER_COLOR = (0.6, 0.6, 0.65)


def check_available() -> None:
    try:
        from pxr import Usd, UsdGeom  # noqa: F401
    except ImportError:
        raise UserError("--format usd needs Pixar's usd-core: pip install 'clothsim[usd]' "
                        "(or pip install usd-core)") from None


def check_out(path) -> None:
    if path.suffix not in SUFFIXES:
        raise UserError(f"--out {path}: a USD file ends in {', '.join(SUFFIXES)} (the suffix picks binary or text)")


def write(log, frames: range, path, tick) -> None:
    from pxr import Gf, Sdf, Usd, UsdGeom, Vt

    from pipeline.stages.export.frames import read_frame

    stage = Usd.Stage.CreateInMemory()
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.y)
    UsdGeom.SetStageMetersPerUnit(stage, UsdGeom.LinearUnits.meters)
    fps = log.frames_per_sec
    stage.SetTimeCodesPerSecond(fps)
    stage.SetFramesPerSecond(fps)
    stage.SetStartTimeCode(frames[0])
    stage.SetEndTimeCode(frames[-1])
    stage.GetRootLayer().documentation = f"clothsim export of {log.path.name} ({log.source})"
    world = UsdGeom.Xform.Define(stage, "/World")
    stage.SetDefaultPrim(world.GetPrim())

    topology = log.topology
    mesh = UsdGeom.Mesh.Define(stage, "/World/Cloth")
    triangles = topology.triangles.astype(np.int32)
    mesh.CreateFaceVertexCountsAttr(Vt.IntArray.FromNumpy(np.full(len(triangles), 3, np.int32)))
    mesh.CreateFaceVertexIndicesAttr(Vt.IntArray.FromNumpy(triangles.ravel()))
    mesh.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)  # a polygon cloth, not a subdivision surface
    mesh.CreateOrientationAttr(UsdGeom.Tokens.rightHanded)  # the topology is wound so a flat cloth faces +y
    mesh.CreateDoubleSidedAttr(True)
    mesh.SetNormalsInterpolation(UsdGeom.Tokens.vertex)
    mesh.CreateDisplayColorAttr(Vt.Vec3fArray([Gf.Vec3f(*CLOTH_COLOR)]))
    st = UsdGeom.PrimvarsAPI(mesh).CreatePrimvar("st", Sdf.ValueTypeNames.TexCoord2fArray, UsdGeom.Tokens.vertex)
    st.Set(Vt.Vec2fArray.FromNumpy(np.ascontiguousarray(topology.uvs, dtype=np.float32)))
    points, normals, extent = mesh.CreatePointsAttr(), mesh.CreateNormalsAttr(), mesh.CreateExtentAttr()
    for index in frames:
        frame = read_frame(log, index)
        points.Set(Vt.Vec3fArray.FromNumpy(frame.positions), Usd.TimeCode(index))
        normals.Set(Vt.Vec3fArray.FromNumpy(frame.normals), Usd.TimeCode(index))
        lo, hi = frame.positions.min(axis=0), frame.positions.max(axis=0)
        extent.Set(Vt.Vec3fArray([Gf.Vec3f(*map(float, lo)), Gf.Vec3f(*map(float, hi))]), Usd.TimeCode(index))
        tick()

    _colliders(stage, log, Gf, Sdf, UsdGeom, Vt)
    _animate_colliders(stage, log, frames, Gf, Usd, UsdGeom)
    stage.GetRootLayer().Export(str(path))


def _animate_colliders(stage, log, frames: range, Gf, Usd, UsdGeom) -> None:
    """A time-sampled transform op, applied after the prim's own placement, on every moving collider."""
    names = moving_colliders(log.scene) if log.colliders_move else []
    ops = {}
    for name in names:
        prim = stage.GetPrimAtPath(f"/World/Colliders/{entity_name(name)}")
        if not prim.IsValid():
            continue
        xformable = UsdGeom.Xformable(prim)
        placed = xformable.GetOrderedXformOps()
        op = xformable.AddTransformOp(opSuffix="motion")
        xformable.SetXformOpOrder([op] + placed)  # the first op is the outermost: pose after placement
        ops[name] = op
    for index in frames if ops else ():
        poses = frame_poses(log, index)
        for name, op in ops.items():
            m = poses.get(name)
            if m is not None:
                op.Set(Gf.Matrix4d(*m.T.ravel().tolist()), Usd.TimeCode(index))  # USD's matrices act on rows


def _colliders(stage, log, Gf, Sdf, UsdGeom, Vt) -> None:
    cloth = log.scene.get("cloth", {})
    if log.colliders:
        UsdGeom.Xform.Define(stage, "/World/Colliders")
    for i, sphere in enumerate(log.scene.get("sphere", [])):
        prim = UsdGeom.Sphere.Define(stage, f"/World/Colliders/sphere_{i}")
        radius = float(sphere["radius"])
        prim.CreateRadiusAttr(radius)
        prim.CreateExtentAttr(Vt.Vec3fArray([Gf.Vec3f(-radius), Gf.Vec3f(radius)]))
        prim.AddTranslateOp().Set(Gf.Vec3d(*map(float, sphere["origin"])))
        prim.CreateDisplayColorAttr(Vt.Vec3fArray([Gf.Vec3f(*COLLIDER_COLOR)]))
        prim.GetPrim().CreateAttribute("clothsim:friction", Sdf.ValueTypeNames.Float).Set(float(sphere["friction"]))
    for i, plane in enumerate(log.scene.get("plane", [])):
        corners = plane_quad(plane["point"], plane["normal"], cloth)
        prim = UsdGeom.Mesh.Define(stage, f"/World/Colliders/plane_{i}")
        prim.CreatePointsAttr(Vt.Vec3fArray.FromNumpy(corners.astype(np.float32)))
        prim.CreateFaceVertexCountsAttr([4])
        prim.CreateFaceVertexIndicesAttr([0, 1, 2, 3])
        prim.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)
        prim.CreateExtentAttr(Vt.Vec3fArray([Gf.Vec3f(*map(float, corners.min(0))),
                                             Gf.Vec3f(*map(float, corners.max(0)))]))
        prim.CreateDisplayColorAttr(Vt.Vec3fArray([Gf.Vec3f(*COLLIDER_COLOR)]))
        prim.GetPrim().CreateAttribute("clothsim:friction", Sdf.ValueTypeNames.Float).Set(float(plane["friction"]))
    for collider in (c for c in log.colliders if c.kind == "mesh"):
        prim = UsdGeom.Mesh.Define(stage, f"/World/Colliders/mesh_{collider.index}")
        prim.CreatePointsAttr(Vt.Vec3fArray.FromNumpy(np.ascontiguousarray(collider.vertices, dtype=np.float32)))
        prim.CreateFaceVertexCountsAttr(Vt.IntArray.FromNumpy(np.full(collider.num_triangles, 3, np.int32)))
        prim.CreateFaceVertexIndicesAttr(Vt.IntArray.FromNumpy(collider.triangles.astype(np.int32).ravel()))
        prim.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)
        prim.CreateOrientationAttr(UsdGeom.Tokens.rightHanded)
        prim.CreateDoubleSidedAttr(not collider.closed)
        prim.CreateExtentAttr(Vt.Vec3fArray([Gf.Vec3f(*map(float, collider.vertices.min(0))),
                                             Gf.Vec3f(*map(float, collider.vertices.max(0)))]))
        prim.CreateDisplayColorAttr(Vt.Vec3fArray([Gf.Vec3f(*COLLIDER_COLOR)]))
        prim.GetPrim().CreateAttribute("clothsim:friction", Sdf.ValueTypeNames.Float).Set(collider.friction)
        prim.GetPrim().CreateAttribute("clothsim:file", Sdf.ValueTypeNames.String).Set(collider.file)
