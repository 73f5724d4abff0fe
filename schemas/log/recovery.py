"""The recovered path: a log without a usable summary (its writer was killed, or the footer is torn) is read
by walking its records from the start and keeping every complete chunk."""
from __future__ import annotations

import io
import struct

from mcap.opcode import Opcode

from schemas.log.chunks import OPCODE_AND_LENGTH, ChunkRef
from schemas.log.format import MAGIC


END, TRUNCATED, EOF = "data end", "truncated", "eof"  # how a walk over the records stopped


def scan_from(f, pos: int, size: int) -> tuple[list, int, str]:
    """Walk the complete records from `pos` up to `size`; return (chunk refs, the position after the last complete
    record, END, TRUNCATED or EOF). A log still being written is read on from that position as it grows."""
    f.seek(pos)
    refs = []
    while pos + OPCODE_AND_LENGTH <= size:
        head = f.read(OPCODE_AND_LENGTH)
        if len(head) < OPCODE_AND_LENGTH:
            break
        opcode, length = head[0], struct.unpack("<Q", head[1:])[0]
        if pos + OPCODE_AND_LENGTH + length > size:
            return refs, pos, TRUNCATED
        if opcode == Opcode.CHUNK:
            body = f.read(length)
            start, end = struct.unpack("<QQ", body[:16])
            refs.append(ChunkRef(pos, start, end))
        elif opcode == Opcode.DATA_END:
            return refs, pos + OPCODE_AND_LENGTH + length, END
        else:
            f.seek(length, io.SEEK_CUR)
        pos += OPCODE_AND_LENGTH + length
    return refs, pos, EOF


def scan_chunks(f, size: int, warnings: list) -> tuple[list, bool]:
    """Walk the records from the start; return (chunk refs, complete?). Stops at the first broken record."""
    refs, pos, ending = scan_from(f, len(MAGIC), size)
    if ending == TRUNCATED:
        warnings.append(f"truncated record at byte {pos}: kept the {len(refs)} complete chunks before it")
    elif ending == EOF:
        warnings.append(f"log ends without a data-end record: kept {len(refs)} complete chunks")
    return refs, ending == END


def frames_in_order(frame_times: dict, warnings: list) -> list:
    """log_time of frames 0, 1, ... as found by scanning, stopping at the first gap: a reader never silently
    skips a frame."""
    count = 0
    while count in frame_times:
        count += 1
    if count < len(frame_times):
        warnings.append(f"frames after {count - 1} are unreachable (frame {count} is missing)")
    return [frame_times[i] for i in range(count)]
