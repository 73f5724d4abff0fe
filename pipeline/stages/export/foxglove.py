"""Foxglove: an MCAP of Foxglove's own schemas, which its 3D panel draws (it draws no other schema).

  /cloth/mesh       foxglove.SceneUpdate, every exported frame: entity "cloth" with one TriangleListPrimitive
                    (the N vertices once, the topology's indices, one colour), in frame "cloth"
  /scene/colliders  foxglove.SceneUpdate, once at t = 0: each sphere a SpherePrimitive, each plane a thin
                    CubePrimitive, each mesh collider a TriangleListPrimitive (entity "mesh_N"), in frame "cloth"
  /tf               foxglove.FrameTransform, once at t = 0: Foxglove's z-up "world" to the cloth's y-up "cloth"
                    frame (+90 degrees about x, so the cloth's +y is the world's +z); and for each moving
                    collider, every exported frame: "cloth" to its own frame ("sphere_0", ...), the logged pose
                    taking its scene placement to the frame's, in which its entity is drawn
  /scene            clothsim.Scene, copied from the log;  /solver/stats  clothsim.SolverStats, copied per frame

log_time = publish_time = the log's (sim_time in nanoseconds). The per-vertex bytes are written with numpy
(protowire.py), the rest by protobuf from schemas/foxglove.desc; no Foxglove package is needed."""
from __future__ import annotations

import math

import numpy as np
from mcap.writer import CompressionType, IndexType, Writer

from pipeline.stages.export import protowire
from pipeline.stages.export.frames import read_frame, read_stats
from pipeline.stages.collider_motion import entity_name, frame_poses, moving_colliders, quaternion
from pipeline.stages.export.geometry import plane_half_size, plane_rotation
from schemas import foxglove, messages
from schemas.log import frame_time_ns

SUFFIX = ".foxglove.mcap"
TOPIC_MESH, TOPIC_COLLIDERS, TOPIC_TF = "/cloth/mesh", "/scene/colliders", "/tf"
WORLD, CLOTH = "world", "cloth"
CLOTH_RGBA = (0.8, 0.25, 0.2, 1.0)
COLLIDER_RGBA = (0.6, 0.6, 0.65, 0.5)
PLANE_THICKNESS = 0.002  # metres
INDEX_TYPES = IndexType.CHUNK | IndexType.MESSAGE | IndexType.METADATA  # no empty attachment index
# field numbers in foxglove.SceneUpdate, SceneEntity and TriangleListPrimitive
UPDATE_ENTITIES, ENTITY_TRIANGLES, TRIANGLES_POINTS, TRIANGLES_INDICES = 2, 12, 2, 5

SceneUpdate, SceneEntity = foxglove.message_class("SceneUpdate"), foxglove.message_class("SceneEntity")
TriangleList = foxglove.message_class("TriangleListPrimitive")
Sphere, Cube = foxglove.message_class("SpherePrimitive"), foxglove.message_class("CubePrimitive")
FrameTransform, Color = foxglove.message_class("FrameTransform"), foxglove.message_class("Color")
Pose, Vector3, Quaternion = (foxglove.message_class(n) for n in ("Pose", "Vector3", "Quaternion"))
Point3 = foxglove.message_class("Point3")


def check_available() -> None:
    """The Foxglove schemas ship with clothsim (schemas/foxglove.desc)."""


def _stamp(ns: int) -> dict:
    return {"seconds": ns // 1_000_000_000, "nanos": ns % 1_000_000_000}


def _pose(position=(0.0, 0.0, 0.0), xyzw=(0.0, 0.0, 0.0, 1.0)):
    x, y, z, w = map(float, xyzw)
    return Pose(position=Vector3(x=float(position[0]), y=float(position[1]), z=float(position[2])),
                orientation=Quaternion(x=x, y=y, z=z, w=w))


def mesh_update(ns: int, positions: np.ndarray, head: bytes, indices: bytes) -> bytes:
    """The /cloth/mesh SceneUpdate of one frame: the entity's fields by protobuf, its triangle list by numpy."""
    entity = SceneEntity(timestamp=_stamp(ns), frame_id=CLOTH, id="cloth").SerializeToString()
    triangles = head + protowire.repeated_points(TRIANGLES_POINTS, positions) + indices
    entity += protowire.length_delimited(ENTITY_TRIANGLES, triangles)
    return protowire.length_delimited(UPDATE_ENTITIES, entity)


def colliders_update(scene: dict, colliders=(), moving=()) -> bytes:
    """`colliders`: the log's (schemas.log.colliders), for the meshes; spheres and planes come from the scene.
    Each is drawn at its scene placement, in frame "cloth", or in a frame of its own if it is in `moving`."""
    cloth, entities = scene.get("cloth", {}), []
    frame_of = {name: entity_name(name) for name in moving}
    for i, s in enumerate(scene.get("sphere", [])):
        d = 2.0 * float(s["radius"])
        entities.append(SceneEntity(timestamp=_stamp(0), frame_id=frame_of.get(f"sphere[{i}]", CLOTH),
                                    id=f"sphere_{i}", spheres=[
            Sphere(pose=_pose(s["origin"]), size=Vector3(x=d, y=d, z=d), color=_color(COLLIDER_RGBA))]))
    for i, p in enumerate(scene.get("plane", [])):
        side = 2.0 * plane_half_size(cloth)
        entities.append(SceneEntity(timestamp=_stamp(0), frame_id=frame_of.get(f"plane[{i}]", CLOTH),
                                    id=f"plane_{i}", cubes=[
            Cube(pose=_pose(p["point"], plane_rotation(p["normal"])), size=Vector3(x=side, y=side, z=PLANE_THICKNESS),
                 color=_color(COLLIDER_RGBA))]))
    for c in (c for c in colliders if c.kind == "mesh"):
        corners = c.vertices[c.triangles.ravel()]  # a triangle list: three points a triangle
        entities.append(SceneEntity(timestamp=_stamp(0), frame_id=frame_of.get(c.name, CLOTH), id=f"mesh_{c.index}",
                                    triangles=[
            TriangleList(pose=_pose(), color=_color(COLLIDER_RGBA),
                         points=[Point3(x=float(x), y=float(y), z=float(z)) for x, y, z in corners])]))
    return SceneUpdate(entities=entities).SerializeToString()


def _color(rgba):
    r, g, b, a = map(float, rgba)
    return Color(r=r, g=g, b=b, a=a)


def world_to_cloth() -> bytes:
    """The cloth frame in Foxglove's z-up world: +90 degrees about x takes the cloth's +y to the world's +z."""
    half = math.pi / 4
    return FrameTransform(timestamp=_stamp(0), parent_frame_id=WORLD, child_frame_id=CLOTH,
                          translation=Vector3(), rotation=Quaternion(x=math.sin(half), y=0.0, z=0.0,
                                                                     w=math.cos(half))).SerializeToString()


def collider_transform(ns: int, name: str, pose: np.ndarray) -> bytes:
    """The FrameTransform from "cloth" to a moving collider's own frame at one frame."""
    x, y, z, w = quaternion(pose[:3, :3])
    b = pose[:3, 3]
    return FrameTransform(timestamp=_stamp(ns), parent_frame_id=CLOTH, child_frame_id=entity_name(name),
                          translation=Vector3(x=float(b[0]), y=float(b[1]), z=float(b[2])),
                          rotation=Quaternion(x=float(x), y=float(y), z=float(z), w=float(w))).SerializeToString()


def write(log, frames: range, path, tick) -> None:
    fps = log.frames_per_sec
    head = TriangleList(pose=_pose(), color=_color(CLOTH_RGBA)).SerializeToString()
    indices = protowire.packed_fixed32(TRIANGLES_INDICES, log.topology.triangles.ravel())
    with open(path, "wb") as f:
        mcap = Writer(f, compression=CompressionType.ZSTD, index_types=INDEX_TYPES)
        mcap.start(profile="", library="clothsim export")
        schemas = {name: mcap.register_schema(name=name, encoding="protobuf", data=data) for name, data in (
            ("foxglove.SceneUpdate", foxglove.DESCRIPTOR_SET), ("foxglove.FrameTransform", foxglove.DESCRIPTOR_SET),
            ("clothsim.Scene", messages.DESCRIPTOR_SET), ("clothsim.SolverStats", messages.DESCRIPTOR_SET))}
        channel = {topic: mcap.register_channel(topic=topic, message_encoding="protobuf", schema_id=schemas[name])
                   for topic, name in ((TOPIC_MESH, "foxglove.SceneUpdate"),
                                       (TOPIC_COLLIDERS, "foxglove.SceneUpdate"),
                                       (TOPIC_TF, "foxglove.FrameTransform"), ("/scene", "clothsim.Scene"),
                                       ("/solver/stats", "clothsim.SolverStats"))}
        sequence = dict.fromkeys(channel, 0)

        def add(topic: str, ns: int, data: bytes) -> None:
            mcap.add_message(channel[topic], log_time=ns, data=data, publish_time=ns, sequence=sequence[topic])
            sequence[topic] += 1

        start = frame_time_ns(frames[0], fps)
        add(TOPIC_TF, start, world_to_cloth())
        moving = moving_colliders(log.scene) if log.colliders_move else []
        add(TOPIC_COLLIDERS, start, colliders_update(log.scene, log.colliders, moving))
        add("/scene", start, _scene_message(log))
        for index in frames:
            frame, ns = read_frame(log, index), frame_time_ns(index, fps)
            add(TOPIC_MESH, ns, mesh_update(ns, frame.positions, head, indices))
            for name, pose in (frame_poses(log, index) if moving else {}).items():
                add(TOPIC_TF, ns, collider_transform(ns, name, pose))
            stats = messages.SolverStats(**read_stats(log, index))
            add("/solver/stats", ns, stats.SerializeToString(deterministic=True))
            tick()
        mcap.add_metadata("clothsim.export", {"log": str(log.path), "source": log.source,
                                              "frames": f"{frames.start}:{frames.stop}:{frames.step}"})
        mcap.finish()


def _scene_message(log) -> bytes:
    import json
    return messages.Scene(scene_json=json.dumps(log.scene, sort_keys=True),
                          solver_json=json.dumps(log.solver, sort_keys=True), schema_version=log.schema_version,
                          source=log.source, clothsim_version=log.versions.get("clothsim", ""),
                          numpy_version=log.versions.get("numpy", ""),
                          numba_version=log.versions.get("numba", "")).SerializeToString(deterministic=True)
