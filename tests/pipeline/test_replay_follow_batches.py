"""replay --follow sends each frame once when the followed file is renamed between two batches of a poll."""
from types import SimpleNamespace

import pipeline.stages.replay_follow as replay_follow


class RenamedAt:
    """A log of `count` frames whose file is gone (renamed over its target) when frame `gone` is first read."""

    def __init__(self, count: int, gone: int, vertices: int):
        self.frame_count, self.gone = count, gone
        self.topology = SimpleNamespace(num_vertices=vertices)
        self.frame_times = list(range(count))

    def frame(self, i):
        if i == self.gone:
            self.gone = None
            raise FileNotFoundError("renamed")
        return SimpleNamespace(frame=i)

    def stats(self, i):
        return {}


def test_a_rename_between_batches_sends_no_frame_twice(monkeypatch):
    sent = []
    monkeypatch.setattr(replay_follow, "send", lambda rec, log, frames, stats, times: sent.extend(f.frame for f in frames))
    log = RenamedAt(count=1000, gone=300, vertices=2500)
    batch = replay_follow.frames_per_batch(log)
    assert batch < 300 < 1000 - batch  # the rename falls after a whole batch was sent
    bar = SimpleNamespace(update=lambda n: None)
    first = replay_follow._send_new(None, log, 0, bar)
    assert first == sent[-1] + 1 and first <= 300  # stopped at the batch holding the lost frame
    assert replay_follow._send_new(None, log, first, bar) == 1000  # the next poll, the file found again
    assert sent == list(range(1000))
