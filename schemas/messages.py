"""Protobuf message classes of the log, built at import from `cloth.desc`, the compiled `cloth.proto`.

Loading the FileDescriptorSet (rather than generated _pb2 code) keeps us independent of the protoc version,
and the same bytes go into every MCAP channel's schema, so any tool can decode the log without our code.
Regenerate `cloth.desc` with `make proto` after editing `cloth.proto`; a test checks the two agree.

Since schema version 2 the array fields are declared packed `repeated float` / `repeated fixed32`, so every
protobuf reader shows numbers. A packed field is one length-delimited run of little-endian values on the
wire, byte for byte the `bytes` field of version 1. clothsim itself reads and writes the arrays through the
WIRE classes, the same messages with those fields declared `bytes` again: numpy in and out, no Python float
per value, and one class for logs of either version.
"""
from __future__ import annotations

from pathlib import Path

from google.protobuf import descriptor_pb2, descriptor_pool, message_factory

PROTO_PATH = Path(__file__).with_name("cloth.proto")
DESCRIPTOR_PATH = Path(__file__).with_name("cloth.desc")
PACKAGE = "clothsim"

DESCRIPTOR_SET: bytes = DESCRIPTOR_PATH.read_bytes()
_pool = descriptor_pool.DescriptorPool()
for _file in descriptor_pb2.FileDescriptorSet.FromString(DESCRIPTOR_SET).file:
    _pool.Add(_file)


def message_class(name: str):
    return message_factory.GetMessageClass(_pool.FindMessageTypeByName(f"{PACKAGE}.{name}"))


Scene = message_class("Scene")
ClothTopology = message_class("ClothTopology")
ClothFrame = message_class("ClothFrame")
SolverStats = message_class("SolverStats")
Colliders = message_class("Colliders")
ColliderPoses = message_class("ColliderPoses")

ARRAY_FIELDS = {"ClothTopology": ("triangles", "uvs", "pinned"), "ClothFrame": ("positions", "normals"),
                "Collider": ("vertices", "triangles"), "ColliderPoses": ("poses",)}


def _wire_pool() -> descriptor_pool.DescriptorPool:
    """The descriptor set with the array fields turned back into `bytes` (same field numbers, same wire type)."""
    pool = descriptor_pool.DescriptorPool()
    for file in descriptor_pb2.FileDescriptorSet.FromString(DESCRIPTOR_SET).file:
        for message in file.message_type:
            for f in message.field:
                if f.name in ARRAY_FIELDS.get(message.name, ()):
                    f.type, f.label = f.TYPE_BYTES, f.LABEL_OPTIONAL
                    f.ClearField("options")
        pool.Add(file)
    return pool


_wire = _wire_pool()


def wire_class(name: str):
    """The message `name` with its array fields as bytes: parses and writes the very bytes message_class does."""
    return message_factory.GetMessageClass(_wire.FindMessageTypeByName(f"{PACKAGE}.{name}"))


WIRE = {name: wire_class(name) for name in ("Scene", "ClothTopology", "ClothFrame", "SolverStats", "Colliders",
                                            "ColliderPoses")}
