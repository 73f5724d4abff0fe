"""`clothsim compare --rrd`: log B on rerun's timeline, each vertex coloured by its distance from the same vertex
in A, with the max and RMS distance plotted beside it. Fed frame by frame by compare_logs' on_frame, sent a
batch at a time, written beside its destination and renamed at the end."""
from __future__ import annotations

import os
import uuid
from pathlib import Path

import numpy as np
import rerun as rr

from pipeline.errors import EXIT_FAILURE, UserError
from pipeline.stages.outputs import side_name
from pipeline.stages.rerun_blueprint import default_blueprint, view_bounds
from pipeline.stages.rerun_entities import (CLOTH, CLOTH_COLOR, FRAME_TIMELINE, SCENE_DOCUMENT, TIME_TIMELINE,
                                            log_static)
from schemas.log import frame_time_ns

DISTANCE_MAX, DISTANCE_RMS = "/compare/distance/max", "/compare/distance/rms"
TOLERANCE_LINE = "/compare/distance/tolerance"
BATCH = 32
# distance / tolerance on a log scale: 1/100 of it or less is the cloth's own colour, the tolerance is yellow,
# 100 times it or more is red
STOPS = np.array([CLOTH_COLOR, (240, 220, 60), (220, 40, 30)], dtype=np.float64)


def distance_colors(distance: np.ndarray, tolerance: float) -> np.ndarray:
    """(N,) metres -> (N, 3) uint8."""
    if tolerance <= 0:
        return np.where(distance[:, None] > 0, STOPS[2], STOPS[0]).astype(np.uint8)
    t = np.clip((np.log10(np.maximum(distance, 1e-300) / tolerance) + 2) / 4, 0, 1) * 2  # 0..2 over the stops
    low = np.minimum(t.astype(int), 1)
    w = (t - low)[:, None]
    return np.round(STOPS[low] * (1 - w) + STOPS[low + 1] * w).astype(np.uint8)


class DistanceRecording:
    def __init__(self, path: Path, log_b, tolerance: float):
        if path.is_dir():
            raise UserError(f"--rrd {path}: is a directory")
        self.path, self.log, self.tolerance = path, log_b, tolerance
        self.tmp = side_name(path)
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            self.tmp.open("wb").close()
        except OSError as exc:
            raise UserError(f"--rrd {path}: cannot write: {exc.strerror or exc}", code=EXIT_FAILURE) from None
        self.rec = rr.RecordingStream("clothsim-compare", recording_id=uuid.uuid4(), send_properties=False)
        self.rec.set_log_time_enabled(False)
        self.rec.set_log_tick_enabled(False)
        bounds = view_bounds(log_b, range(log_b.frame_count)) or ((0, 0, 0), (1, 1, 1))
        plots = [("distance from A (m)", "/compare/distance")]
        self.rec.set_sinks(rr.FileSink(self.tmp), default_blueprint=default_blueprint(bounds, plots))
        self.rec.send_recording_name(f"{log_b.path.stem} coloured by distance")
        log_static(self.rec, log_b, (np.asarray(bounds[0], float) + bounds[1]) / 2)
        topology = log_b.topology  # white albedo: it multiplies the vertex colours, which carry the distance
        self.rec.log(CLOTH, rr.Mesh3D.from_fields(triangle_indices=topology.triangles,
                                                  vertex_texcoords=topology.uvs, albedo_factor=(255, 255, 255)),
                     static=True)
        self.rec.log(SCENE_DOCUMENT, rr.TextDocument(
            f"# B = {log_b.path.name}, coloured by its distance from A\n\nThe cloth's colour: its own up to "
            f"1/100 of the tolerance ({tolerance:g} m), yellow at the tolerance, red at 100 times it.\n",
            media_type=rr.MediaType.MARKDOWN), static=True)
        for path_, name in ((DISTANCE_MAX, "max"), (DISTANCE_RMS, "rms"), (TOLERANCE_LINE, "tolerance")):
            self.rec.log(path_, rr.SeriesLines(names=name), static=True)
        self.pending = []

    def add(self, frame, distance: np.ndarray) -> None:
        self.pending.append((frame, distance_colors(distance, self.tolerance), float(distance.max()),
                             float(np.sqrt(np.mean(distance ** 2)))))
        if len(self.pending) >= BATCH:
            self._send()

    def _send(self) -> None:
        frames = [p[0] for p in self.pending]
        count, vertices = len(frames), frames[0].positions.shape[0]
        indexes = [rr.TimeColumn(FRAME_TIMELINE, sequence=[f.frame for f in frames]),
                   rr.TimeColumn(TIME_TIMELINE, duration=np.asarray(
                       [frame_time_ns(f.frame, self.log.frames_per_sec) for f in frames], dtype="timedelta64[ns]"))]
        self.rec.send_columns(CLOTH, indexes, rr.Mesh3D.columns(
            vertex_positions=np.concatenate([f.positions for f in frames]),
            vertex_normals=np.concatenate([f.normals for f in frames]),
            vertex_colors=np.concatenate([p[1] for p in self.pending])).partition([vertices] * count))
        for path_, values in ((DISTANCE_MAX, [p[2] for p in self.pending]),
                              (DISTANCE_RMS, [p[3] for p in self.pending]),
                              (TOLERANCE_LINE, [self.tolerance] * count)):
            self.rec.send_columns(path_, indexes, rr.Scalars.columns(scalars=np.asarray(values, float)))
        self.pending.clear()

    def finish(self) -> None:
        if self.pending:
            self._send()
        self.rec.flush(timeout_sec=10.0)
        self.rec.disconnect()
        os.replace(self.tmp, self.path)

    def abandon(self) -> None:
        try:
            self.rec.disconnect()
        finally:
            self.tmp.unlink(missing_ok=True)
