"""The choice between one thread and two for the serial kernel's lanes (engine/lane_threads.py):
pure Python, fed with launch times as advance() feeds it."""

import pytest

from taichi_pile.engine import lane_threads as lt

N = 10_000
TRIAL = int(lt.PROBE_S / (N * lt.FIRST_GUESS))  # the launch of a choice never timed


def test_two_threads_first_then_one_tried_when_another_process_takes_a_cpu():
    choice = lt.LaneThreads()
    assert choice.next_launch(N, 10**6) == (2, TRIAL)
    choice.record(2, N, TRIAL, 30.0, 60.0)  # the first launch compiles: not timed, tried again
    assert choice.seconds_per_disc_step[2] is None and choice.next_launch(N, 10**6) == (2, TRIAL)
    choice.record(2, N, TRIAL, 0.04, 0.079)
    per_disc_step = 0.04 / (TRIAL * N)
    assert choice.seconds_per_disc_step[2] == pytest.approx(per_disc_step)
    threads, steps = choice.next_launch(N, 10**6)
    assert threads == 2 and steps == pytest.approx(lt.CHUNK_S / (N * per_disc_step), abs=1)
    assert choice.next_launch(N, 7) == (2, 7)  # never more steps than asked for
    choice.record(2, N, 10**6, 100.0, 199.0)  # an idle machine: both lanes had a CPU throughout
    assert choice.next_launch(N, 10**6)[0] == 2  # one thread is never compiled
    choice.record(2, N, 100, 0.5, 0.7)  # 1.4 CPUs, and slow: another process took one
    assert choice.next_launch(N, 10**6)[0] == 1  # one thread's compiling launch,
    choice.record(1, N, 100, 20.0, 20.0)
    threads, steps = choice.next_launch(N, 10**6)  # then its trial
    assert (threads, steps) == (1, TRIAL) and choice.seconds_per_disc_step[1] is None
    choice.record(1, N, steps, 0.02, 0.02)  # faster than two threads sharing a CPU
    assert choice.faster() == 1 and choice.next_launch(N, 10**6)[0] == 1


def test_the_slower_is_tried_again_and_taken_when_it_has_become_the_faster():
    choice = lt.LaneThreads()
    for threads in (2, 1):
        choice.record(threads, 1000, 10, 5.0)  # compiling
    choice.record(2, 1000, 1000, 0.01)  # 1e-8 s a disc-step
    choice.record(1, 1000, 1000, 0.02)  # 2e-8
    assert choice.faster() == 2
    choice.next_launch(1000, 10**9)  # the retry of the compiling launch, done
    choice.record(2, 1000, 500_000, lt.PROBE_EVERY_S)  # stepping on two threads for a while
    threads, steps = choice.next_launch(1000, 10**9)
    assert threads == 1 and steps == pytest.approx(lt.PROBE_S / (1000 * 2e-8), abs=1)  # a trial
    assert choice.since_probe == 0.0 and choice.next_launch(1000, 10**9)[0] == 2
    choice.record(2, 1000, 1000, 0.05)  # another process has taken a CPU: two threads wait
    assert choice.faster() == 1 and choice.next_launch(1000, 10**9)[0] == 1


def test_launches_too_short_to_time_alone_are_timed_together():
    choice = lt.LaneThreads()
    choice.record(2, 1000, 10, 1.0)  # compiling
    for _ in range(3):
        choice.record(2, 1000, 10, 0.25 * lt.MIN_TIMED_S)
    assert choice.seconds_per_disc_step[2] is None  # 0.75 MIN_TIMED_S so far
    choice.record(2, 1000, 10, 0.5 * lt.MIN_TIMED_S)
    assert choice.seconds_per_disc_step[2] == pytest.approx(1.25 * lt.MIN_TIMED_S / 40_000)
