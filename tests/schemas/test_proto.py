"""The compiled descriptor set the log embeds must be exactly what cloth.proto compiles to."""
from __future__ import annotations

import subprocess
import sys

import pytest
from google.protobuf import descriptor_pb2

from schemas import messages


def test_descriptor_set_matches_the_proto_source(tmp_path):
    pytest.importorskip("grpc_tools", reason="grpcio-tools (the test extra) compiles cloth.proto")
    out = tmp_path / "cloth.desc"
    subprocess.run([sys.executable, "-m", "grpc_tools.protoc", f"-I{messages.PROTO_PATH.parent}",
                    "--include_imports", f"--descriptor_set_out={out}", str(messages.PROTO_PATH)], check=True)
    fresh = descriptor_pb2.FileDescriptorSet.FromString(out.read_bytes())
    shipped = descriptor_pb2.FileDescriptorSet.FromString(messages.DESCRIPTOR_SET)
    assert fresh == shipped, "schemas/cloth.desc is stale: run `make proto`"


def test_messages_carry_the_contract_fields():
    fields = {name: {f.name for f in getattr(messages, name).DESCRIPTOR.fields}
              for name in ("Scene", "ClothTopology", "ClothFrame", "SolverStats")}
    assert {"scene_json", "solver_json", "schema_version"} <= fields["Scene"]
    assert {"num_width_points", "num_height_points", "triangles", "uvs", "pinned"} <= fields["ClothTopology"]
    assert fields["ClothFrame"] == {"frame", "sim_time", "positions", "normals"}
    assert {"frame", "sim_time", "substeps", "wall_time", "kinetic_energy", "max_strain",
            "constraint_corrections", "object_contacts", "self_contacts"} <= fields["SolverStats"]
