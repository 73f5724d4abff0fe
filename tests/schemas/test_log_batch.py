"""The frames a LogWriter holds back (schemas/log/batch.py): encoded into the very bytes the message class
writes, written when the batch is full, old or closed, and never changing the file."""
from __future__ import annotations

import io

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from schemas.log import LogWriter, open_log
from schemas.log import batch as batch_module
from schemas.log.batch import FrameBatch
from schemas.log.format import STATS_FIELDS, TOPIC_FRAME, WIRE_TOPICS, f32_bytes
from sim import Simulator, build_model

STATS = dict.fromkeys(STATS_FIELDS, 0)
floats32 = st.floats(width=32, allow_nan=True, allow_infinity=True)


@settings(max_examples=200, deadline=None)
@given(frame=st.integers(0, 2**64 - 1), sim_time=st.floats(allow_nan=True), vertices=st.integers(0, 40),
       data=st.data())
def test_a_held_frame_is_the_message_class_bytes(frame, sim_time, vertices, data):
    values = st.lists(floats32, min_size=3 * vertices, max_size=3 * vertices)
    positions = np.array(data.draw(values), np.float64).reshape(vertices, 3)
    normals = np.array(data.draw(values), np.float32).reshape(vertices, 3)
    batch = FrameBatch()
    batch.add(frame, sim_time, positions, normals, STATS)
    (_, _, message, _), = batch.take()
    expected = WIRE_TOPICS[TOPIC_FRAME](frame=frame, sim_time=sim_time, positions=f32_bytes(positions, 3),
                                        normals=f32_bytes(normals, 3)).SerializeToString(deterministic=True)
    assert bytes(message) == expected


def _add(batch, frame, vertices=2500):
    return batch.add(frame, frame / 90, np.zeros((vertices, 3)), np.zeros((vertices, 3)), STATS)


def test_a_batch_holds_a_megabyte_of_frames_then_asks_to_be_written():
    batch = FrameBatch()
    assert _add(batch, 0)  # the first frame goes at once: a run killed early still has it
    batch.take()
    ready = [_add(batch, i) for i in range(1, 18)]
    assert ready == [False] * 16 + [True]  # 17 frames of 60 kB fit in 1 MB
    assert [frame for frame, *_ in batch.take()] == list(range(1, 18)) and len(batch) == 0


def test_a_frame_held_too_long_asks_for_the_batch_to_be_written(monkeypatch):
    clock = iter([100.0, 100.2, 100.5, 100.8])
    monkeypatch.setattr(batch_module.time, "monotonic", lambda: next(clock))
    batch = FrameBatch()
    _add(batch, 0, 4)
    batch.take()
    assert [_add(batch, i, 4) for i in range(1, 4)] == [False, False, True]  # frame 1 has waited 0.6 s


def test_frames_slower_than_the_wait_are_written_as_they_come(monkeypatch):
    clock = iter([100.0, 100.6, 101.2])
    monkeypatch.setattr(batch_module.time, "monotonic", lambda: next(clock))
    batch = FrameBatch()
    assert [_add(batch, i, 4) for i in range(3)] == [True, True, True]


def test_batch_bytes_zero_writes_every_frame_at_once():
    batch = FrameBatch(max_bytes=0)
    assert batch.add(0, 0.0, np.zeros((4, 3)), np.zeros((4, 3)), STATS)


def test_the_held_frames_are_copies():
    batch, positions = FrameBatch(), np.ones((4, 3))
    batch.add(0, 0.0, positions, positions, STATS)
    positions[:] = 7.0  # the solver moves on
    (_, _, message, _), = batch.take()
    assert np.frombuffer(bytes(message)[-48:], "<f4").tolist() == [1.0] * 12


def _log_bytes(model, frames, batch_bytes):
    stream = io.BytesIO()
    writer = LogWriter(stream, batch_bytes=batch_bytes)
    writer.write_header({"simulation": {"frames_per_sec": 90}}, {}, "test", {}, 50, 50, model.triangles,
                        model.uvs, model.pinned_indices)
    for frame in frames:
        writer.write_frame(frame.index, frame.sim_time, frame.positions, frame.normals, frame.stats)
    writer.close()
    return stream.getvalue()


def test_holding_frames_back_changes_no_byte_of_the_file(reference_scene):
    model = build_model(reference_scene("pinned2"))
    frames = []
    for frame in Simulator(model).frames(40):
        frame.positions, frame.normals = frame.positions.copy(), frame.normals.copy()
        frames.append(frame)
    assert _log_bytes(model, frames, 0) == _log_bytes(model, frames, batch_module.MAX_BYTES)


def test_held_frames_reach_the_disk_when_flushed_and_on_close(tmp_path, reference_scene):
    scene = reference_scene("pinned2")
    model, path = build_model(scene), tmp_path / "held.mcap"
    rest, normals = model.rest_positions, np.tile([0.0, 1.0, 0.0], (2500, 1))
    with open(path, "wb") as f:
        writer = LogWriter(f)
        writer.write_header(scene, {}, "test", {}, 50, 50, model.triangles, model.uvs, model.pinned_indices)
        for i in range(3):
            writer.write_frame(i, i / 90, rest + i, normals, STATS)
        assert writer.frames_written == 1  # frame 0 went at once; 1 and 2 are held, lost if the run is killed
        writer.flush_frames()
        assert writer.frames_written == 3
        writer.write_frame(3, 3 / 90, rest + 3, normals, STATS)
        writer.close()
    log = open_log(path)
    assert log.finalised and log.frame_count == 4
    assert [log.frame(i).positions[0, 0] - rest[0, 0] for i in range(4)] == pytest.approx([0, 1, 2, 3])


def test_a_closed_writer_takes_no_frame():
    writer = LogWriter(io.BytesIO())
    writer.close()
    with pytest.raises(ValueError, match="closed"):
        writer.write_frame(0, 0.0, np.zeros((4, 3)), np.zeros((4, 3)), STATS)
