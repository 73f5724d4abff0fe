"""The choice between the threaded and the one-thread substep loop: it follows the timings, and it never
changes the result."""
from __future__ import annotations

import numpy as np
import pytest

from sim import Simulator, build_model
from sim.thread_choice import (CONFIRM_SUBSTEPS, FIRST_INTERVAL, PROBE_SUBSTEPS, SEGMENT_SUBSTEPS,
                               ThreadChoice)

SLOW, FAST = 1e-3, 1e-4  # seconds per substep


def quiet(threaded: bool) -> ThreadChoice:
    """A choice on a 2-core machine where nothing else wants a core."""
    return ThreadChoice(threaded=threaded, cores=2, others=lambda: 0)


def run_frame(choice: ThreadChoice, substeps: int, cost, wakes: list | None = None) -> list:
    """One frame through the choice, each loop costing cost[threaded] per substep; the timed segments it ran
    (the untimed ones that wake the threads go to `wakes`)."""
    segments, remaining = [], substeps
    choice.start_frame()
    while remaining:
        threaded, n, timed = choice.next_segment(remaining)
        choice.record(threaded, n, cost[threaded] * n)
        (segments if timed else wakes if wakes is not None else []).append((threaded, n))
        remaining -= n
    choice.end_frame()
    return segments


def test_threads_are_woken_by_an_untimed_substep_before_they_are_timed():
    choice, wakes = quiet(threaded=False), []
    segments = run_frame(choice, 30, {True: FAST, False: SLOW}, wakes)  # a quiet machine: threads win
    assert segments[0] == (False, PROBE_SUBSTEPS) and segments[1] == (True, PROBE_SUBSTEPS)
    assert wakes == [(True, 1)]  # once, before the probe; the confirmation follows the probe awake
    assert choice.threaded


def test_the_first_frame_times_the_other_loop_and_keeps_the_faster():
    choice = quiet(threaded=True)
    segments = run_frame(choice, 30, {True: SLOW, False: FAST})  # a busy machine: threads are slow
    assert segments[0] == (True, PROBE_SUBSTEPS)  # the loop in use, timed first
    assert segments[1] == (False, PROBE_SUBSTEPS)  # the probe
    assert segments[2] == (False, CONFIRM_SUBSTEPS)  # won, so confirmed before the flip
    assert not choice.threaded and all(not t for t, _ in segments[3:])


def test_a_probe_that_loses_costs_only_the_probe():
    choice = quiet(threaded=True)
    segments = run_frame(choice, 30, {True: FAST, False: SLOW})  # a quiet machine: threads win
    assert segments[:2] == [(True, PROBE_SUBSTEPS), (False, PROBE_SUBSTEPS)]
    assert all(t for t, _ in segments[2:]) and max(n for _, n in segments) == SEGMENT_SUBSTEPS
    assert choice.threaded and choice.flips == 0
    assert choice.substeps_run == {True: 30 - PROBE_SUBSTEPS, False: PROBE_SUBSTEPS}  # what make bench scale shows


def test_probes_grow_rarer_while_the_choice_holds():
    choice = quiet(threaded=True)
    probed = [any(not t for t, _ in run_frame(choice, 30, {True: FAST, False: SLOW})) for _ in range(80)]
    gaps = np.diff(np.flatnonzero(probed)) - 1  # frames between probes
    assert list(gaps[:3]) == [2 * FIRST_INTERVAL, 4 * FIRST_INTERVAL, 8 * FIRST_INTERVAL]


def test_a_loop_that_turns_slow_is_probed_at_once_and_handed_over():
    choice = quiet(threaded=True)
    run_frame(choice, 30, {True: FAST, False: SLOW})  # the choice holds: whole frames from now on
    busy = {True: 10 * SLOW, False: SLOW}  # load arrives: threads wait
    assert run_frame(choice, 30, busy) == [(True, 30)]
    segments = run_frame(choice, 30, busy)  # the next frame starts with a probe
    assert segments[:2] == [(False, PROBE_SUBSTEPS), (False, CONFIRM_SUBSTEPS)] and not choice.threaded
    assert all(not t for t, _ in segments) and choice.interval == FIRST_INTERVAL


def test_threads_are_not_probed_while_other_processes_hold_the_cores():
    choice = ThreadChoice(threaded=False, cores=2, others=lambda: 1)  # one busy process beside us
    frames = [run_frame(choice, 30, {True: FAST, False: SLOW}) for _ in range(40)]  # a lucky timing would win
    assert not any(t for segments in frames for t, _ in segments) and not choice.threaded
    assert choice.interval > FIRST_INTERVAL  # and the skipped probes count as held: rarer checks


def test_others_runnable_counts_a_busy_process_beside_us():
    """A process spinning on a core is runnable nearly whenever /proc is read, so it is counted; this
    process's own threads never are (the test's one thread is running while it reads). The kernel sums its
    per-core run queues without a lock: in a full test run one read in 50 once missed it (a count of 0)."""
    import subprocess
    import sys
    from sim.thread_choice import others_runnable
    busy = subprocess.Popen([sys.executable, "-c", "while True: pass"])
    try:
        stat = f"/proc/{busy.pid}/stat"
        while open(stat).read().rsplit(")", 1)[1].split()[0] != "R":  # until it spins
            pass
        counts = [others_runnable() for _ in range(50)]
    finally:
        busy.kill()
        busy.wait()
    assert all(isinstance(c, int) for c in counts), counts
    assert sum(c >= 1 for c in counts) >= 45, counts


class Alternating(ThreadChoice):
    """Flips at every segment, in segments of 3 substeps: both loops take turns inside every frame."""

    def next_segment(self, remaining):
        self.threaded = not self.threaded
        return self.threaded, min(3, remaining), True


@pytest.mark.parametrize("scene_name", ["selfCollision", "sphere"])
def test_switching_loops_gives_the_same_trajectory_bit_for_bit(reference_scene, scene_name):
    scene = reference_scene(scene_name, "cloth.num_width_points=20", "cloth.num_height_points=20",
                            "cloth.pinned=[]")
    model = build_model(scene)
    one_thread = Simulator(model, parallel=False)
    switching = Simulator(model, parallel=True, chunks=2)
    switching.integrator.thread_choice = Alternating()
    for a, b in zip(one_thread.frames(12), switching.frames(12)):
        assert np.array_equal(a.positions, b.positions), f"frame {a.index}"
    assert np.array_equal(one_thread.state.last_positions, switching.state.last_positions)


def test_one_thread_turning_slow_on_a_full_machine_does_not_call_in_the_threads():
    choice = ThreadChoice(threaded=False, cores=2, others=lambda: 1)
    run_frame(choice, 30, {True: FAST, False: SLOW})
    noisy = {True: FAST, False: 2 * SLOW}  # the other process took our core for a while
    frames = [run_frame(choice, 30, noisy if i % 2 else {True: FAST, False: SLOW}) for i in range(20)]
    assert not any(t for segments in frames for t, _ in segments) and choice.probes == 0


def test_one_thread_turning_slow_on_a_quiet_machine_probes_the_threads():
    choice = quiet(threaded=False)
    for _ in range(4):
        run_frame(choice, 30, {True: SLOW, False: FAST})  # threads lose, and the choice settles
    probes = choice.probes
    run_frame(choice, 30, {True: SLOW, False: 2 * FAST})
    assert choice.probes == probes + 1


def test_a_run_that_starts_on_a_full_machine_never_runs_threaded():
    choice = ThreadChoice(threaded=True, cores=2, others=lambda: 1)
    frames = [run_frame(choice, 30, {True: 10 * SLOW, False: SLOW}) for _ in range(10)]
    assert not any(t for segments in frames for t, _ in segments) and not choice.threaded
