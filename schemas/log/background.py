"""BackgroundLogWriter: a LogWriter on a thread of its own, so that encoding, compressing and writing run beside
the solver instead of on its thread.

Each frame is copied (as float32, the log's own precision, so the copy is also the conversion) and put on a
bounded queue: memory stays flat, and a disk slower than the solver slows the solver instead of growing the
queue. The writer thread makes the very calls a LogWriter would, in the same order, so the bytes are the same.
An error on the writer thread (a full disk) is raised in the caller at its next call, after which the queue
is drained and nothing more is written."""
from __future__ import annotations

import queue
import threading

import numpy as np

from schemas.log.writer import LogWriter

QUEUE_FRAMES = 8  # about 0.5 MB of a 50x50 cloth, 13 MB of a 256x256 one


class BackgroundLogWriter:
    def __init__(self, stream, queue_frames: int = QUEUE_FRAMES, **writer_options):
        self._writer = LogWriter(stream, **writer_options)
        self._queue = queue.Queue(maxsize=queue_frames)
        self._error = None
        self._thread = threading.Thread(target=self._drain, name="clothsim-log-writer", daemon=True)
        self._thread.start()
        self.closed = False

    @property
    def frames_written(self) -> int:
        """Frames the writer thread has written so far (the queue may hold more)."""
        return self._writer.frames_written

    def _drain(self) -> None:
        while True:
            call, args = self._queue.get()
            try:
                if self._error is None:
                    getattr(self._writer, call)(*args)
            except BaseException as exc:  # kept for the caller, whose next call raises it
                self._error = exc
            finally:
                self._queue.task_done()
            if call == "close":
                return

    def _put(self, call: str, *args) -> None:
        if self._error is not None:
            raise self._error
        if self.closed:
            raise ValueError("the log is closed")
        self._queue.put((call, args))

    def write_header(self, *args) -> None:
        self._put("write_header", *args)

    def write_frame(self, frame: int, sim_time: float, positions, normals, stats: dict) -> None:
        self._put("write_frame", frame, sim_time, np.array(positions, dtype="<f4"), np.array(normals, dtype="<f4"),
                  dict(stats))

    def close(self, status: str = "complete", reason: str = "", warm_up_s: float | None = None) -> None:
        """Write what is queued, the run record and the summary; waits for the disk. A second call does nothing."""
        if self.closed:
            return
        self._put("close", status, reason, warm_up_s)
        self.closed = True
        self._thread.join()
        if self._error is not None:
            raise self._error
