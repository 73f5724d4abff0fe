"""Protobuf's wire format written by hand where numpy can do a whole array at once: the per-vertex parts of a
foxglove.TriangleListPrimitive. A message is the concatenation of its fields, so these bytes are appended to
the rest of the message as the protobuf library serialises it.

  a field:        key = (number << 3) | wire type, as a varint, then the value
  LEN (type 2):   a varint byte count, then the bytes (a sub-message, or a packed run of numbers)
  I64 (type 1):   8 little-endian bytes (double);  I32 (type 5): 4 (fixed32, float)"""
from __future__ import annotations

import numpy as np

LEN, I64 = 2, 1


def varint(value: int) -> bytes:
    out = bytearray()
    while True:
        byte, value = value & 0x7F, value >> 7
        if value:
            out.append(byte | 0x80)
        else:
            out.append(byte)
            return bytes(out)


def key(number: int, wire_type: int) -> bytes:
    return varint(number << 3 | wire_type)


def length_delimited(number: int, payload: bytes) -> bytes:
    """A LEN field: a sub-message or a packed run."""
    return key(number, LEN) + varint(len(payload)) + payload


def packed_fixed32(number: int, values) -> bytes:
    """A packed `repeated fixed32` field: the uint32 values as little-endian bytes."""
    return length_delimited(number, np.ascontiguousarray(values, dtype="<u4").tobytes())


# one foxglove.Point3 {double x = 1; double y = 2; double z = 3;} as a repeated field's element, 29 bytes
_POINT = np.dtype([("key", "u1"), ("size", "u1"), ("kx", "u1"), ("x", "<f8"), ("ky", "u1"), ("y", "<f8"),
                   ("kz", "u1"), ("z", "<f8")])
POINT_BODY = 27  # three keys and three doubles


def repeated_points(number: int, positions: np.ndarray) -> bytes:
    """`repeated Point3` field `number` holding every row of an (N, 3) array, every coordinate written (zeros
    too, which protobuf's own serialiser would leave out; readers take either)."""
    rows = np.empty(len(positions), _POINT)
    rows["key"], rows["size"] = key(number, LEN)[0], POINT_BODY
    rows["kx"], rows["ky"], rows["kz"] = key(1, I64)[0], key(2, I64)[0], key(3, I64)[0]
    rows["x"], rows["y"], rows["z"] = positions[:, 0], positions[:, 1], positions[:, 2]
    return rows.tobytes()
