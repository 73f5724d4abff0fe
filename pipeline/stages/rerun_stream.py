"""One recording of a log on rerun's timeline, however it is fed: `replay` from a finished log, `replay --follow`
from a growing one and `simulate`'s live view from the solver. All three start it here and send frames through
rerun_entities.send_frames, so what a viewer shows cannot differ between them."""
from __future__ import annotations

import uuid

import numpy as np
import rerun as rr

from pipeline.stages.rerun_blueprint import default_blueprint
from pipeline.stages.rerun_entities import log_static, send_frames
from schemas.log import frame_time_ns


def new_recording() -> rr.RecordingStream:
    rec = rr.RecordingStream("clothsim", recording_id=uuid.uuid4(), send_properties=False)
    rec.set_log_time_enabled(False)  # wall-clock and tick timelines would only add noise to a replay
    rec.set_log_tick_enabled(False)
    return rec


def begin(rec: rr.RecordingStream, sinks: list, log, bounds, name: str) -> None:
    """The layout framed on `bounds`, the recording's name and the static scene of `log` (a LogReader)."""
    rec.set_sinks(*sinks, default_blueprint=default_blueprint(bounds))
    rec.send_recording_name(name)
    log_static(rec, log, (np.asarray(bounds[0]) + bounds[1]) / 2)


def send(rec: rr.RecordingStream, log, frames: list, stats: list, times_ns: list | None = None,
         poses=None) -> None:
    """A batch of consecutive frames (LogFrame-like: frame, positions, normals) and their stats dicts, at
    `times_ns` (default: the log's frame clock). The moving colliders' poses come from `poses` (anything with
    the LogReader's scene, colliders_move and collider_poses(frame)), by default the log itself."""
    times = times_ns if times_ns is not None else [frame_time_ns(f.frame, log.frames_per_sec) for f in frames]
    send_frames(rec, frames, stats, times, np.asarray(log.topology.pinned, dtype=np.intp),
                log if poses is None else poses)
