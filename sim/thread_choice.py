"""Which substep loop runs, the threaded one or the one-thread one, chosen by timing both on live substeps.

On a quiet machine numba's threads make pinned2 about 1.3x faster. On a busy one they make it many times
slower: the threaded loop meets its threads twice a substep, and when another process holds a core every
meeting waits for the scheduler to hand one back (measured: 2 threaded substeps took 18 ms where one thread
took 1 ms, with the other core busy). No setting is right for both, and the load changes while a run goes on.

So a frame runs in segments, each timed, and every segment goes to the loop that was faster per substep when
last timed. The loop not in use is timed now and then by a probe of PROBE_SUBSTEPS: probes come every few
frames at first and grow rarer while the choice holds (the interval doubles up to MAX_INTERVAL frames). A
probe that wins is confirmed by a second before the choice flips, so one lucky timing costs two short probes,
not a frame on the wrong loop. A segment of the loop in use that turns much slower than the one before it
(load arrived) calls for a probe at once. While other processes keep all cores but ours busy (as /proc
shows), the threads are not probed at all: there is no core for them, and timings on such a machine are too
noisy to trust (a lucky probe now and then sent whole segments to the threads). The cost of a substep drifts as
the cloth folds and collides (0.3 to 0.6 ms at 50x50 over pinned2's first second), so loops are only ever
compared on timings taken back to back.

A probe times the threaded loop only once its threads are awake: numba's threads sleep while one thread runs
(and between frames), and waking them on this 2-vCPU machine cost more than the substeps a probe times (2
threaded substeps timed at 6.9 ms on a quiet machine, against 0.4 ms once running), so such a probe is preceded
by one substep, threaded but not timed. Both loops give the same result bit for bit, so the choice changes the speed
only."""
from __future__ import annotations

import os

PROBE_SUBSTEPS = 2  # a probe of the loop not in use (a frame has 30 at the reference's step)
CONFIRM_SUBSTEPS = 4  # a winning probe is run again, this long, before the choice flips
SEGMENT_SUBSTEPS = 10  # the chosen loop, timed, in segments this long until the choice has held once, then in
# whole frames: each kernel call costs some 50 us of dispatch, and each restart of the threads more
FIRST_INTERVAL = 4  # frames between probes after a flip
MAX_INTERVAL = 128  # ... and at most, while the choice holds (1.4 s of a 90 fps run)
SLOWDOWN = 1.5  # a segment this much slower per substep than the last one of its loop calls for a probe
THREADS_MARGIN = 0.9  # threads run only while they take under 0.9x one thread's time per substep: a near
# tie goes to one thread, whose speed a busy machine hurts far less


def others_runnable() -> int | None:
    """Tasks running or ready to run on this machine that are not this process's own threads, read from /proc
    (Linux); None where that cannot be read. A busy process is always among them, however a timing falls."""
    try:
        with open("/proc/loadavg") as f:
            running = int(f.read().split()[3].split("/")[0])
        mine = 0
        for task in os.listdir("/proc/self/task"):
            with open(f"/proc/self/task/{task}/stat") as f:
                stat = f.read()
            mine += stat[stat.rindex(")") + 2] == "R"
        return running - mine
    except (OSError, ValueError, IndexError):
        return None


class ThreadChoice:
    def __init__(self, threaded: bool = True, cores: int | None = None, others=others_runnable):
        """cores: the machine's (default os.cpu_count()); others: how many other tasks want a core now."""
        self.cores = cores or os.cpu_count() or 1
        self._others = others
        self.threaded = threaded  # the current choice
        self.per_substep = {True: None, False: None}  # seconds, when each loop was last timed
        self.interval = FIRST_INTERVAL
        self._countdown = 0  # frames until the next probe: the first frame probes
        self._probing = None  # "baseline" (the loop in use, never timed yet), "probe", "confirm" or None
        self._choice_at_probe = threaded
        self._awake = False  # the threads ran the last segment: the next threaded one can be timed
        self._waking = False  # the segment handed out is the untimed substep that wakes them
        self.probes = self.flips = 0
        self.substeps_run = {True: 0, False: 0}  # by each loop, probes included (make bench scale prints it)

    def start_frame(self) -> None:
        if self._countdown <= 0 and (not self.threaded or self.per_substep[True] is None) and not self._core_free():
            self.threaded = False  # no core for threads: held, and a run that starts so never times them at all
            self._countdown = self.interval = min(2 * self.interval, MAX_INTERVAL)
        if self._countdown <= 0:
            first = self.per_substep[self.threaded] is None
            self._probing, self._choice_at_probe = "baseline" if first else "probe", self.threaded
            self.probes += 1
        self._countdown -= 1
        self._awake = False

    def next_segment(self, remaining: int) -> tuple[bool, int, bool]:
        """(threaded?, substeps, timed?) of the next segment of a frame with `remaining` substeps left: an
        untimed one wakes the threads."""
        threaded, substeps = self._planned()
        probing = self._probing is not None
        self._waking = probing and threaded and not self._awake and remaining > 1
        if self._waking:
            return True, 1, False
        return threaded, min(substeps, remaining), True

    def _planned(self) -> tuple[bool, int]:
        if self._probing == "baseline":
            return self.threaded, PROBE_SUBSTEPS
        if self._probing == "probe":
            return not self.threaded, PROBE_SUBSTEPS
        if self._probing == "confirm":
            return not self.threaded, CONFIRM_SUBSTEPS
        settled = self.interval > FIRST_INTERVAL  # the choice held at a probe since it last changed
        return self.threaded, (1 << 30) if settled else SEGMENT_SUBSTEPS

    def record(self, threaded: bool, substeps: int, seconds: float) -> None:
        """A segment's timing: the estimate of its loop, and the choice for the next segment."""
        self.substeps_run[threaded] += substeps
        self._awake = threaded
        if self._waking:  # not timed: the threads were asleep
            self._waking = False
            return
        before = self.per_substep[threaded]
        self.per_substep[threaded] = seconds / substeps
        threads, one = self.per_substep[True], self.per_substep[False]
        timed = threads is not None and one is not None
        faster = timed and (threads < THREADS_MARGIN * one) != self.threaded  # the loop not in use is better
        if self._probing == "baseline":
            self._probing = "probe"
        elif self._probing == "probe":
            self._probing = "confirm" if faster else None
        elif self._probing == "confirm":
            self._probing = None
            if faster:
                self._flip()
        elif before is not None and seconds / substeps > SLOWDOWN * before \
                and (self.threaded or self._core_free()):  # the loop in use turned slow (on a full machine,
            # one thread turns slow by itself now and then, and the threads would only lose)
            self._probing = "probe"  # now, or at the next frame's start if this one is done
            self._countdown = min(self._countdown, 0)
            self.probes += 1

    def end_frame(self) -> None:
        """Probes come rarer while the choice holds, often again after it changed."""
        self._probing = None
        if self._countdown < 0:  # this frame probed
            held = self.threaded == self._choice_at_probe
            self.interval = min(2 * self.interval, MAX_INTERVAL) if held else FIRST_INTERVAL
            self._countdown = self.interval

    def _core_free(self) -> bool:
        """Whether threads could have a core each: while other processes take all but ours, a probe of the
        threads would only lose, and on a noisy timing now and then win, so it is not made."""
        others = self._others()
        return others is None or others <= self.cores - 2

    def _flip(self) -> None:
        self.threaded = not self.threaded
        self.flips += 1
        self.interval = FIRST_INTERVAL  # the load changed: look again soon
        self._countdown = min(self._countdown, FIRST_INTERVAL)
