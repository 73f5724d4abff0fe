"""`make foxglove-proto`: regenerate schemas/foxglove.desc, the FileDescriptorSet of the Foxglove messages that
`clothsim export --format foxglove` writes (foxglove.SceneUpdate and foxglove.FrameTransform with everything
they import), from the foxglove-schemas-protobuf package (a test dependency; clothsim itself never imports it).
tests/schemas/test_foxglove_desc.py checks the shipped file against the package."""
from __future__ import annotations

import sys

from google.protobuf import descriptor_pb2

from schemas.foxglove import DESCRIPTOR_PATH, MESSAGES


def build() -> bytes:
    import importlib
    out, seen = descriptor_pb2.FileDescriptorSet(), set()

    def add(file_descriptor) -> None:  # dependencies first, each file once
        if file_descriptor.name in seen:
            return
        for dependency in file_descriptor.dependencies:
            add(dependency)
        seen.add(file_descriptor.name)
        proto = descriptor_pb2.FileDescriptorProto()
        file_descriptor.CopyToProto(proto)
        out.file.append(proto)

    for name in MESSAGES:
        module = importlib.import_module(f"foxglove_schemas_protobuf.{name}_pb2")
        add(getattr(module, name).DESCRIPTOR.file)
    return out.SerializeToString(deterministic=True)


def main() -> int:
    DESCRIPTOR_PATH.write_bytes(build())
    print(f"wrote {DESCRIPTOR_PATH}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
