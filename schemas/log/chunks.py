"""A log's chunks, found by the summary's index or by scanning, and read one at a time with the CRC checked."""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from mcap.data_stream import ReadDataStream
from mcap.records import Chunk
from mcap.stream_reader import breakup_chunk

OPCODE_AND_LENGTH = 9  # bytes before a record's body: 1 opcode, 8 length


@dataclass
class ChunkRef:
    offset: int  # file offset of the chunk record's opcode
    start: int  # message_start_time
    end: int  # message_end_time


def chunk_records(path: Path, ref: ChunkRef) -> list:
    """The chunk's records (channels, messages); raises on a corrupt chunk. The CRC is checked so that flipped
    bytes never replay as garbage."""
    with open(path, "rb") as f:
        f.seek(ref.offset + OPCODE_AND_LENGTH)
        chunk = Chunk.read(ReadDataStream(f))
    return breakup_chunk(chunk, validate_crc=True)


def chunk_records_or_skip(path: Path, ref: ChunkRef, warnings: list) -> list:
    """chunk_records, but a corrupt chunk becomes a warning and is never looked at again: the rest of the log
    stays readable."""
    try:
        return chunk_records(path, ref)
    except Exception as exc:
        warnings.append(f"chunk at byte {ref.offset} is corrupt ({exc.__class__.__name__}): skipped")
        ref.start, ref.end = 1, 0  # never matches a time again
        return []
