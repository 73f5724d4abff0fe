"""`simulate --spawn / --connect`: each frame sent to rerun as it is made, as `replay` would send it from the log.

The static scene is the log's own header, read back from the file being written (the writer flushes it before
frame 0), and frames go through rerun_stream/rerun_entities like a replay's, so the live view and a replay cannot
drift apart, and the view never touches what reaches the log.

The solver's thread only copies a frame (as float32, the log's own values) onto a bounded queue. A sender thread
does the rest: it sends what has queued as one batch, then waits for the viewer to take it (rerun's flush, which
releases the GIL). While it waits, the queue fills and its oldest frames are dropped from the view, never from the
log: a slow viewer costs the solver one copy a frame. A viewer that is not there, goes away, or takes nothing for
STALL_S ends the view with one warning line, and the run goes on."""
from __future__ import annotations

import os
import sys
import threading
import time
from collections import deque
from pathlib import Path

import numpy as np

from pipeline.stages.rerun_viewer import not_listening, spawn_viewer

QUEUE_VERTICES = 1 << 17  # frames waiting for the sender: 52 at 50x50, 2 at 256x256 (about 3 MB)
BATCH_S = 0.25  # the sender sends this often (or when the queue is half full): a call per entity costs about 4 ms
# however many frames it carries, so at 50x50 a quarter second's 25 frames cost 0.45 ms each, one frame 4 ms
FLUSH_S = 1.0  # the sender waits this long for the viewer to take a batch
STALL_S = 10.0  # a viewer that takes nothing for this long is given up
HEADER_S = 10.0  # how long to wait for the log's header to be readable (a writer on its own thread)
CLOSE_S = 10.0  # at the end, how long the frames still queued may take to go
SPAWN_WAIT_S = 10.0


# Recordings whose viewer took nothing: rerun's drop of one waits for that viewer for ever (and blocks every new
# recording meanwhile), so they are kept here, never dropped; a command that made one leaves with os._exit.
_ABANDONED = []


class ViewLost(Exception):
    """The viewer is gone: the message says why, in one line. stalled: it is there but takes nothing."""

    def __init__(self, message: str, stalled: bool = False):
        super().__init__(message)
        self.stalled = stalled


class LiveView:
    """Give `on_frame` to the simulate loop; `start(log_path, name)` before the first frame, `close()` after."""

    def __init__(self, urls: list, spawn: bool = False, every: int = 1, warn=None, stall_s: float = STALL_S):
        self.urls, self.spawn, self.every, self.stall_s = list(urls), spawn, max(1, every), stall_s
        self.warn = warn or (lambda line: print(line, file=sys.stderr, flush=True))
        self.sent = self.dropped = 0
        self.busy_s = 0.0  # the sender's time in rerun's calls
        self.cpu_s = 0.0  # the sender thread's CPU time, rerun's encoding included (for the bench)
        self.lost: str | None = None
        self.stuck = False  # rerun still holds on to a viewer that takes nothing: the process cannot exit normally
        self._queue: deque | None = None
        self._wake, self._closing = threading.Event(), threading.Event()
        self._thread: threading.Thread | None = None
        self._final: Path | None = None

    def start(self, log_path: Path, name: str, vertices: int) -> None:
        """Check the viewers are there (else one warning, no view) and start the sender."""
        os.environ.setdefault("RUST_LOG", "off")  # before rerun loads: the one warning says what was lost
        import rerun as rr  # here, not on the sender: frame 0 must not wait in a queue while rerun loads

        from pipeline.stages.rerun_stream import new_recording
        rec = new_recording()
        self._rec = rec  # never dropped on the sender's thread (see _ABANDONED)
        if self.spawn:
            spawn_viewer(rec)
        for url in self.urls:
            reason = not_listening(url, SPAWN_WAIT_S if self.spawn else 0.0)
            if reason:
                return self._lose(f"{url}: {reason}")
        self._queue = deque(maxlen=max(2, min(64, QUEUE_VERTICES // max(vertices, 1))))
        self._thread = threading.Thread(target=self._send_all, daemon=True, name="clothsim-live-view",
                                        args=(rec, [rr.GrpcSink(url) for url in self.urls], Path(log_path), name))
        self._thread.start()

    def on_frame(self, frame) -> None:
        """On the solver's thread: a copy of the frame for the view, or nothing when the view is off."""
        if self._queue is None or self.lost is not None or frame.index % self.every:
            return
        if len(self._queue) == self._queue.maxlen:
            self.dropped += 1  # the oldest, which append pushes out
        self._queue.append((frame.index, frame.sim_time, np.array(frame.positions, dtype="<f4"),
                            np.array(frame.normals, dtype="<f4"), dict(frame.stats),
                            getattr(frame, "collider_poses", None)))
        if len(self._queue) in (1, self._queue.maxlen // 2):  # the first to wait, or time to hurry the sender
            self._wake.set()

    def close(self, final_log: Path | None = None) -> None:
        """Send what is queued (for at most CLOSE_S) and the scene text of the finished log, then let go."""
        if self._thread is None:
            return
        self._final = final_log
        self._closing.set()
        self._wake.set()
        self._thread.join(CLOSE_S + self.stall_s)
        if self._thread.is_alive():
            self.stuck = True
            self._lose("the viewer did not take the last frames in time")

    def _lose(self, reason: str) -> None:
        if self.lost is None:
            self.lost = reason
            self.warn(f"clothsim simulate: warning: live view lost: {reason}; the run goes on, the log is whole")

    def _send_all(self, rec, sinks: list, log_path: Path, name: str) -> None:
        from pipeline.stages import rerun_stream
        from pipeline.stages.rerun_blueprint import live_bounds
        from pipeline.stages.rerun_entities import log_document
        from schemas.log import LogFrame, open_log
        begun = False
        try:
            first = self._next_batch()  # frame 0 is made after the header is written
            if first is None:
                return
            header = self._header(log_path)
            rerun_stream.begin(rec, sinks, header, live_bounds(header, first[0][2]), name)
            begun = True
            batch, stalled = first, 0.0
            while batch is not None:
                sent_at = time.monotonic()
                rerun_stream.send(rec, header, [LogFrame(*item[:4]) for item in batch], [item[4] for item in batch],
                                  poses=_BatchPoses(header, batch))
                self.sent += len(batch)
                stalled = self._flush(rec, stalled)
                self.busy_s += time.monotonic() - sent_at
                batch = self._next_batch(sent_at)
            if self._final is not None:
                log_document(rec, open_log(self._final))
            self._flush(rec, 0.0, CLOSE_S)
        except ViewLost as exc:
            if exc.stalled:
                self.stuck = True
                _ABANDONED.append(rec)
            self._lose(str(exc))
        except Exception as exc:  # whatever breaks the view must not break the run
            self._lose(f"{exc.__class__.__name__}: {(str(exc).splitlines() or [''])[0]}")
        finally:
            if begun and self.lost is None:
                rec.disconnect()
            self.cpu_s = time.thread_time()

    def _header(self, log_path: Path):
        """The log's header as a LogReader, what log_static draws (the writer may still be writing it)."""
        from pipeline.stages.rerun_entities import LIVE
        from schemas.log import LogError, open_log
        deadline = time.monotonic() + HEADER_S
        while True:
            try:
                header = open_log(log_path)
                break
            except LogError as exc:
                if time.monotonic() > deadline:
                    raise ViewLost(f"the log's header did not become readable ({exc})") from None
                time.sleep(0.05)
        header.run, header.warnings = {"status": LIVE}, []  # the log is not damaged: it is being written
        return header

    def _next_batch(self, since: float = 0.0) -> list | None:
        """Every frame queued, oldest first, once BATCH_S has passed since `since` (or the queue is half full, or
        the run ended); None once the run has ended with nothing left."""
        while True:
            remaining = BATCH_S - (time.monotonic() - since)
            if remaining > 0 and not self._closing.is_set() and len(self._queue) < self._queue.maxlen // 2:
                self._wake.wait(remaining)
                self._wake.clear()
                continue
            batch = []
            while self._queue:
                batch.append(self._queue.popleft())
            if batch:
                return batch
            if self._closing.is_set():
                return None
            self._wake.wait(0.5)
            self._wake.clear()

    def _flush(self, rec, stalled: float, timeout: float = FLUSH_S) -> float:
        """Wait for the viewer to take what was sent; the seconds it has now taken nothing for."""
        started = time.monotonic()
        try:
            rec.flush(timeout_sec=timeout)
            return 0.0
        except RuntimeError as exc:
            line = (str(exc).splitlines() or [""])[0]
            if "timed out" not in line.lower():
                raise ViewLost(f"the viewer went away ({line})") from None
        stalled += time.monotonic() - started
        if stalled >= self.stall_s:
            raise ViewLost(f"the viewer took nothing for {stalled:.0f} s", stalled=True)
        return stalled


class _BatchPoses:
    """The moving colliders' poses of a batch of queued frames, as the log will hold them (frame.collider_poses),
    for rerun_stream.send: the header read at the start knows none of the frames since."""

    def __init__(self, header, batch: list):
        self.scene = header.scene
        self._poses = {item[0]: item[5] for item in batch}
        self.colliders_move = any(p is not None for p in self._poses.values())

    def collider_poses(self, index: int):
        return self._poses.get(index)
