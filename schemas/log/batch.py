"""FrameBatch: the frames a LogWriter holds back, already as /cloth/frame message bytes, to write several in a row.

Writing one frame between two solver frames ran 2-3x slower than the same calls in a row: the solver leaves the
interpreter's code and the writer's buffers out of the caches every time. Measured on pinned2 50x50 (2 cores),
writing 16 frames at a time took 0.35-0.39 ms a frame against 0.65-0.69 ms one at a time. So each frame is
copied into a slot, and the slots are written when they are full, when the oldest has waited MAX_WAIT_S, or at
once when frames come slower than that (holding them back would save nothing). So a killed run loses under a
second of frames. Memory stays flat: the slots are allocated once, for the first frame's size.

A slot is the frame's ClothFrame message itself. Protobuf writes a message's fields in field-number order, each
field's bytes the same as in a message holding that field alone, so the library encodes the array fields'
prefixes once per run and each frame's frame and sim_time; numpy converts the arrays to float32 straight into
place. That is one copy of the arrays where encoding through the message class made four, and a test checks
the bytes against SerializeToString."""
from __future__ import annotations

import time

import numpy as np

from schemas.log.format import TOPIC_FRAME, WIRE_TOPICS

MAX_BYTES = 1 << 20  # of float32 positions and normals: 17 frames at 50x50, 2 at 128x128, 1 from 182x182 up
MAX_FRAMES = 32  # however small the frames: past this, holding more saved little
MAX_WAIT_S = 0.5  # longest a frame waits for the frames after it
_HEAD = 32  # room for fields 1-2 (frame, a varint of at most 10 bytes, sim_time, 8) and their tags
_WIRE = WIRE_TOPICS[TOPIC_FRAME]


def _field_prefix(name: str, nbytes: int) -> bytes:
    """The tag and length the library writes before `nbytes` of the array field `name` (none when empty)."""
    alone = _WIRE(**{name: bytes(nbytes)}).SerializeToString(deterministic=True)
    return alone[:len(alone) - nbytes]


class _Slot:
    """One frame's message buffer: [room for the head][positions prefix][positions][normals prefix][normals]."""

    def __init__(self, positions_shape, normals_shape, sizes, prefixes):
        self.buffer = bytearray(_HEAD + sum(map(len, prefixes)) + sum(sizes))
        at, views = _HEAD, []
        for prefix, size, shape in zip(prefixes, sizes, (positions_shape, normals_shape)):
            self.buffer[at:at + len(prefix)] = prefix
            at += len(prefix)
            views.append(np.frombuffer(self.buffer, "<f4", size // 4, at).reshape(shape))
            at += size
        self.positions, self.normals = views

    def message(self, frame: int, sim_time: float) -> memoryview:
        head = _WIRE(frame=frame, sim_time=sim_time).SerializeToString(deterministic=True)
        start = _HEAD - len(head)
        self.buffer[start:_HEAD] = head
        return memoryview(self.buffer)[start:]


class FrameBatch:
    def __init__(self, max_bytes: int = MAX_BYTES, max_wait_s: float = MAX_WAIT_S):
        """max_bytes 0: hold no frame (each is written as it comes)."""
        self.max_bytes, self.max_wait_s = max_bytes, max_wait_s
        self._slots = []  # allocated for the first frame's shapes
        self._held = []  # (frame, sim_time, stats) of the frames in slots 0.., in order
        self._oldest = self._last = -float("inf")  # when the oldest held frame and the last frame came

    def __len__(self) -> int:
        return len(self._held)

    def fits(self, positions, normals) -> bool:
        """Whether the frame can join the held ones: a frame of another size (a malformed log, written on
        purpose) has the batch written first, then gets slots of its own size."""
        if not self._held:
            return True
        slot = self._slots[0]
        return (np.shape(positions), np.shape(normals)) == (slot.positions.shape, slot.normals.shape)

    def add(self, frame: int, sim_time: float, positions, normals, stats: dict) -> bool:
        """Hold a copy of the frame (see fits); True when the batch is to be written now (take)."""
        positions, normals = np.asarray(positions), np.asarray(normals)
        if not self.fits(positions, normals):
            raise ValueError(f"frame {frame}: positions {positions.shape} and normals {normals.shape} do not fit "
                             "the frames held; take() them first")
        if not self._slots or (positions.shape, normals.shape) != (self._slots[0].positions.shape,
                                                                    self._slots[0].normals.shape):
            count = min(MAX_FRAMES, max(1, self.max_bytes // max(4 * (positions.size + normals.size), 1)))
            sizes = [4 * positions.size, 4 * normals.size]
            prefixes = [_field_prefix("positions", sizes[0]), _field_prefix("normals", sizes[1])]
            self._slots = [_Slot(positions.shape, normals.shape, sizes, prefixes) for _ in range(count)]
        slot = self._slots[len(self._held)]
        np.copyto(slot.positions, positions, casting="unsafe")  # as astype: what f32_bytes would write
        np.copyto(slot.normals, normals, casting="unsafe")
        self._held.append((frame, sim_time, dict(stats)))
        now = time.monotonic()
        slow, self._last = now - self._last >= self.max_wait_s, now
        if len(self._held) == 1:
            self._oldest = now
        return len(self._held) == len(self._slots) or now - self._oldest >= self.max_wait_s or slow

    def take(self):
        """The held frames as (frame, sim_time, ClothFrame message bytes, stats), in order; the batch is empty
        after. Each message is a view of its slot: use it before the next add."""
        held, self._held = self._held, []
        return [(frame, sim_time, slot.message(frame, sim_time), stats)
                for slot, (frame, sim_time, stats) in zip(self._slots, held)]
