"""A log's chunks, found by the summary's index or by scanning, and read one at a time with the CRC checked."""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import lz4.frame
import zstandard
from mcap.data_stream import ReadDataStream
from mcap.records import Chunk
from mcap.stream_reader import breakup_chunk

OPCODE_AND_LENGTH = 9  # bytes before a record's body: 1 opcode, 8 length


@dataclass
class ChunkRef:
    offset: int  # file offset of the chunk record's opcode
    start: int  # message_start_time
    end: int  # message_end_time


class ChunkSizeError(ValueError):
    """A chunk whose records do not come to the uncompressed size its header declares."""


def _frame_size_matches(chunk: Chunk, offset: int, codec: str, content_size: int) -> None:
    if content_size >= 0 and content_size != chunk.uncompressed_size:
        raise ChunkSizeError(f"chunk at byte {offset} declares {chunk.uncompressed_size} uncompressed bytes "
                             f"but its {codec} frame holds {content_size}")


def _decompressed(chunk: Chunk, offset: int) -> Chunk:
    """The chunk with its records uncompressed, their size checked against the declared one. A false declared
    size can neither pass unnoticed (the library trusts the frame's own size) nor make us allocate it: the
    frame's content size, which the codec checks as it decompresses, must equal it, and a frame without one
    is streamed."""
    if chunk.compression == "zstd":
        content_size = zstandard.frame_content_size(chunk.data)
        _frame_size_matches(chunk, offset, "zstd", content_size)
        dctx = zstandard.ZstdDecompressor()
        data = dctx.decompress(chunk.data) if content_size >= 0 else dctx.decompressobj().decompress(chunk.data)
    elif chunk.compression == "lz4":
        content_size = lz4.frame.get_frame_info(chunk.data)["content_size"]
        _frame_size_matches(chunk, offset, "lz4", content_size or -1)  # 0: the frame does not say
        data = lz4.frame.decompress(chunk.data)  # sized by the frame's own count (checked) or streamed
    elif chunk.compression == "":
        data = chunk.data
    else:
        raise ValueError(f"chunk at byte {offset} uses compression {chunk.compression!r}, which no MCAP "
                         f"library here reads")
    if len(data) != chunk.uncompressed_size:
        raise ChunkSizeError(f"chunk at byte {offset} declares {chunk.uncompressed_size} uncompressed bytes but "
                             f"holds {len(data)}")
    return Chunk(compression="", data=data, message_start_time=chunk.message_start_time,
                 message_end_time=chunk.message_end_time, uncompressed_crc=chunk.uncompressed_crc,
                 uncompressed_size=len(data))


def chunk_records(path: Path, ref: ChunkRef) -> list:
    """The chunk's records (channels, messages); raises on a corrupt chunk. The CRC and the declared size are
    checked so that flipped bytes never replay as garbage."""
    with open(path, "rb") as f:
        f.seek(ref.offset + OPCODE_AND_LENGTH)
        chunk = Chunk.read(ReadDataStream(f))
    return breakup_chunk(_decompressed(chunk, ref.offset), validate_crc=True)


def chunk_records_or_skip(path: Path, ref: ChunkRef, warnings: list) -> list:
    """chunk_records, but a corrupt chunk becomes a warning and is never looked at again: the rest of the log
    stays readable."""
    try:
        return chunk_records(path, ref)
    except Exception as exc:
        skip_corrupt(ref, exc, warnings)
        return []


def skip_corrupt(ref: ChunkRef, exc: Exception, warnings: list) -> None:
    """Say why the chunk is unreadable, and make sure it is never looked at again."""
    warnings.append(f"{exc}: corrupt, skipped" if isinstance(exc, ChunkSizeError) else
                    f"chunk at byte {ref.offset} is corrupt ({exc.__class__.__name__}): skipped")
    ref.start, ref.end = 1, 0  # never matches a time again
