"""The Foxglove messages an export writes, built at import from `foxglove.desc` (as messages.py is from
cloth.desc), so clothsim needs no Foxglove package: foxglove.SceneUpdate and foxglove.FrameTransform with all
they import. The same bytes are each channel's schema, so Foxglove (or any MCAP tool) decodes them.

The file is generated from the foxglove-schemas-protobuf package by `make foxglove-proto`."""
from __future__ import annotations

from pathlib import Path

from google.protobuf import descriptor_pb2, descriptor_pool, message_factory

DESCRIPTOR_PATH = Path(__file__).with_name("foxglove.desc")
MESSAGES = ("SceneUpdate", "FrameTransform")


def _load():
    data = DESCRIPTOR_PATH.read_bytes()
    pool = descriptor_pool.DescriptorPool()
    for file in descriptor_pb2.FileDescriptorSet.FromString(data).file:
        pool.Add(file)
    return data, pool


DESCRIPTOR_SET, _pool = _load() if DESCRIPTOR_PATH.exists() else (b"", None)


def message_class(name: str):
    """foxglove.<name> (SceneUpdate, SceneEntity, TriangleListPrimitive, FrameTransform, Color, Pose, ...)."""
    return message_factory.GetMessageClass(_pool.FindMessageTypeByName(f"foxglove.{name}"))
