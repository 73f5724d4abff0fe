"""The recovered path: a log without a usable summary (its writer was killed, or the footer is torn) is read
by walking its records from the start and keeping every complete chunk."""
from __future__ import annotations

import io
import struct

from mcap.opcode import Opcode

from schemas.log.chunks import OPCODE_AND_LENGTH, ChunkRef
from schemas.log.format import MAGIC


def scan_chunks(f, size: int, warnings: list) -> tuple[list, bool]:
    """Walk the records from the start; return (chunk refs, complete?). Stops at the first broken record."""
    f.seek(len(MAGIC))
    refs, pos = [], len(MAGIC)
    while pos + OPCODE_AND_LENGTH <= size:
        head = f.read(OPCODE_AND_LENGTH)
        if len(head) < OPCODE_AND_LENGTH:
            break
        opcode, length = head[0], struct.unpack("<Q", head[1:])[0]
        if pos + OPCODE_AND_LENGTH + length > size:
            warnings.append(f"truncated record at byte {pos}: kept the {len(refs)} complete chunks before it")
            return refs, False
        if opcode == Opcode.CHUNK:
            body = f.read(length)
            start, end = struct.unpack("<QQ", body[:16])
            refs.append(ChunkRef(pos, start, end))
        elif opcode == Opcode.DATA_END:
            return refs, True
        else:
            f.seek(length, io.SEEK_CUR)
        pos += OPCODE_AND_LENGTH + length
    warnings.append(f"log ends without a data-end record: kept {len(refs)} complete chunks")
    return refs, False


def frames_in_order(frame_times: dict, warnings: list) -> list:
    """log_time of frames 0, 1, ... as found by scanning, stopping at the first gap: a reader never silently
    skips a frame."""
    count = 0
    while count in frame_times:
        count += 1
    if count < len(frame_times):
        warnings.append(f"frames after {count - 1} are unreachable (frame {count} is missing)")
    return [frame_times[i] for i in range(count)]
