"""schemas/foxglove.desc, the Foxglove schemas an export embeds, must be the foxglove-schemas-protobuf package's."""
from __future__ import annotations

import importlib

import pytest
from google.protobuf import descriptor_pb2

from schemas import foxglove


def _shipped() -> dict:
    files = descriptor_pb2.FileDescriptorSet.FromString(foxglove.DESCRIPTOR_SET).file
    return {f"{f.package}.{m.name}": m for f in files for m in f.message_type}


def test_the_shipped_set_holds_what_an_export_writes():
    shipped = _shipped()
    for name in ("SceneUpdate", "SceneEntity", "TriangleListPrimitive", "SpherePrimitive", "CubePrimitive",
                 "FrameTransform", "Point3", "Color", "Pose"):
        assert f"foxglove.{name}" in shipped, name
    assert "google.protobuf.Timestamp" in shipped


def test_every_shipped_message_matches_the_package():
    pytest.importorskip("foxglove_schemas_protobuf", reason="foxglove-schemas-protobuf (the test extra)")
    for full_name, shipped in _shipped().items():
        package, name = full_name.split(".", 1) if full_name.startswith("foxglove.") else (None, None)
        if package is None:
            continue
        proto = descriptor_pb2.DescriptorProto()
        getattr(importlib.import_module(f"foxglove_schemas_protobuf.{name}_pb2"), name).DESCRIPTOR.CopyToProto(proto)
        fields = {(f.name, f.number, f.type, f.label, f.type_name) for f in proto.field}
        assert {(f.name, f.number, f.type, f.label, f.type_name) for f in shipped.field} <= fields, \
            f"{full_name} differs from foxglove-schemas-protobuf's: run `make foxglove-proto`"
