"""GrowingLog: a log that another process is still writing, read as it grows (`clothsim replay --follow`).

The writer's header reaches the file in a chunk of its own before frame 0 (LogWriter.write_header), and each
frame chunk as it completes; a reader walks the records from where it last stopped (recovery.scan_from) and
reads only the chunks that are new. The log is done once its data-end record is there and its summary reads:
then the reader is the finalised log itself, with the run record. A side log renamed over its target when its
run completes is found again under the new name (same file, same inode)."""
from __future__ import annotations

import os
from pathlib import Path

from mcap.records import Channel, Message

from schemas.log.chunks import chunk_records_or_skip
from schemas.log.format import MAGIC, TOPIC_FRAME, TOPIC_STATS, WIRE_TOPICS, LogError
from schemas.log.reader import LogReader, open_log
from schemas.log.recovery import END, scan_from


class GrowingLog:
    def __init__(self, path):
        self.path = Path(path)
        self.log: LogReader | None = None  # once the header is readable
        self.finished = False  # the writer has finalised the log: no frame will be added
        self._pos, self._times, self._ended, self._inode = len(MAGIC), {}, False, None
        self._stats = set()  # log_time of every stats message read

    def poll(self) -> int:
        """Read what the writer has added since the last call; the number of new frames readable in order.
        Raises LogError for a file that is missing or is not a clothsim log (one being created is neither)."""
        if self.finished:
            return 0
        before = self.log.frame_count if self.log is not None else 0
        if self.log is None and not self._open():
            return 0
        if not self.path.exists():
            self._follow_rename()
        if self._ended or self.log.finalised:
            self._finish()
        else:
            self._read_on()
        return self.log.frame_count - before

    def _open(self) -> bool:
        """The header, once it is there; a finalised log is read by its index at once."""
        try:
            stat = self.path.stat()
        except FileNotFoundError:
            raise LogError(f"{self.path}: no such log file") from None
        if stat.st_size <= len(MAGIC):
            return False
        try:
            log = open_log(self.path)
        except LogError:
            with open(self.path, "rb") as f:
                if f.read(len(MAGIC)) != MAGIC:
                    raise
            return False  # an MCAP whose header chunk is not complete yet
        self._inode = stat.st_ino
        if not log.finalised:  # read on from the first chunk, frame by frame as chunks land
            log._chunks, log.frame_times, log.frame_count, log.warnings = [], [], 0, []
        self.log = log
        return True

    def _read_on(self) -> None:
        log = self.log
        with open(self.path, "rb") as f:
            stat = os.fstat(f.fileno())
            if stat.st_ino != self._inode:  # a run with --force renamed its own log over this one
                raise LogError(f"{self.path}: was replaced by another log while it was being followed")
            refs, self._pos, ending = scan_from(f, self._pos, stat.st_size)
        for ref in refs:
            log._chunks.append(ref)
            for record in chunk_records_or_skip(self.path, ref, log.warnings):
                if isinstance(record, Channel):
                    log._channels[record.id] = record.topic
                elif isinstance(record, Message) and log._channels.get(record.channel_id) == TOPIC_FRAME:
                    frame = WIRE_TOPICS[TOPIC_FRAME].FromString(record.data).frame
                    self._times.setdefault(frame, record.log_time)
                elif isinstance(record, Message) and log._channels.get(record.channel_id) == TOPIC_STATS:
                    self._stats.add(record.log_time)
        # frames in order, never past a gap, each once its stats are there too (a chunk may end between the two)
        while log.frame_count in self._times and self._times[log.frame_count] in self._stats:
            log.frame_times.append(self._times[log.frame_count])
            log.frame_count += 1
        log._cache = (None, None)
        if ending == END:
            self._ended = True
            self._finish()

    def _follow_rename(self) -> None:
        """The file was renamed (a --force run's side log, put over its target when complete): find it by its
        inode in the same folder, and read on under the new name."""
        for entry in os.scandir(self.path.parent):
            if entry.is_file(follow_symlinks=False) and entry.inode() == self._inode:
                self.path = self.log.path = Path(entry.path)
                return
        raise LogError(f"{self.path}: was removed while it was being followed")

    def _finish(self) -> None:
        """The log as its writer finalised it, once the summary after the data end is in the file."""
        try:
            final = open_log(self.path)
        except LogError:
            return
        if final.finalised:
            self.log, self.finished = final, True
