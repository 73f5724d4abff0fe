"""Protobuf message classes of the log, built at import from `cloth.desc`, the compiled `cloth.proto`.

Loading the FileDescriptorSet (rather than generated _pb2 code) keeps us independent of the protoc version,
and the same bytes go into every MCAP channel's schema, so any tool can decode the log without our code.
Regenerate `cloth.desc` with `make proto` after editing `cloth.proto`; a test checks the two agree.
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
