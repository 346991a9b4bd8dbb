"""Whether the serial kernel's lanes (lanes.py) run on two threads or in turn on one, chosen
from the speeds advance() measures.

Both give the same numbers to the last bit (tested), so the choice changes only the wall time.
Two threads are the faster on an idle two-core machine (about 2x on a dense bed of 1e4 discs),
but their meetings spin: when another process takes one of the CPUs (a second run, a browser),
a lane waits for its partner's time slice at every meeting, and one thread is then the faster
(1.1e7 disc-steps/s against 7.7e6 on two, the 1e4 bed beside a busy loop). So advance() steps
on two threads, times its launches, and keeps the latest speed of each choice in seconds per
disc-step. Two spinning lanes use two CPUs the whole launch; when they got less than
SHARED_BELOW CPUs on average (the process's CPU time over the wall time), another process took
some, and one thread is tried for PROBE_S. From then on advance() steps with the faster and
tries the other every PROBE_EVERY_S, since the other process may end or come back. On an idle
machine the one-thread kernel is never compiled. Launches are cut to at most CHUNK_S, so that
a long advance can change its mind. The first launch of each choice compiles its kernel: it is
not timed, and the next launch is its trial.
"""

from __future__ import annotations

SHARED_BELOW = 1.8  # CPUs the two lanes had on average, below which one thread is tried
PROBE_EVERY_S = 5.0  # seconds of stepping between two trials of the slower choice
PROBE_S = 0.05  # the length of a trial
CHUNK_S = 0.5  # the longest launch
MIN_TIMED_S = 2e-3  # launches are timed in stretches of at least this: a start costs some 30 us
FIRST_GUESS = 1e-7  # seconds per disc-step of a choice never timed (a dense bed is 2-9e-8)


class LaneThreads:
    """The measured choice between one thread and two for one Simulation (see the module
    docstring); pure Python, no Taichi."""

    def __init__(self):
        self.seconds_per_disc_step: dict[int, float | None] = {1: None, 2: None}
        self.since_probe = 0.0  # seconds of stepping since the last trial (or the start)
        # launches too short to time alone add up until they are long enough: [disc-steps, s]
        self._pending = {1: [0, 0.0], 2: [0, 0.0]}
        self._launched = {1: False, 2: False}
        self._retry: int | None = None  # the choice whose trial was its compiling launch
        self.launches = {1: 0, 2: 0}  # launches so far of each choice
        self.cpus_of_two = 2.0  # the CPUs the last timed launch on two threads had

    def faster(self) -> int:
        """The choice to step with: the faster of the two timed, else two threads."""
        one, two = self.seconds_per_disc_step[1], self.seconds_per_disc_step[2]
        return 1 if one is not None and two is not None and one < two else 2

    def next_launch(self, n_discs: int, steps_left: int) -> tuple[int, int]:
        """(threads, steps) of the next launch of `steps_left` to go in a world of n_discs."""
        one, two = self.seconds_per_disc_step[1], self.seconds_per_disc_step[2]
        if self._retry is not None:
            threads, length = self._retry, PROBE_S
            self._retry = None
        elif (one is None and two is not None and self.cpus_of_two < SHARED_BELOW) or (
                one is not None and two is not None and self.since_probe >= PROBE_EVERY_S):
            threads, length = 3 - self.faster(), PROBE_S  # a trial of the other
            self.since_probe = 0.0
        else:
            threads = self.faster()
            length = CHUNK_S if self.seconds_per_disc_step[threads] is not None else PROBE_S
        per_step = max(n_discs, 1) * (self.seconds_per_disc_step[threads] or FIRST_GUESS)
        return threads, max(1, min(steps_left, int(length / per_step)))

    def record(self, threads: int, n_discs: int, steps: int, seconds: float,
               cpu_seconds: float | None = None) -> None:
        """A launch of `steps` steps on `threads` threads took `seconds` of wall time and
        `cpu_seconds` of this process's CPU time (None: not known)."""
        self.launches[threads] += 1
        if not self._launched[threads]:  # it compiled the kernel: not its speed
            self._launched[threads] = True
            self._retry = threads
            return
        self.since_probe += seconds
        pending = self._pending[threads]
        pending[0] += steps * max(n_discs, 1)
        pending[1] += seconds
        if pending[1] >= MIN_TIMED_S and pending[0] > 0:
            self.seconds_per_disc_step[threads] = pending[1] / pending[0]
            self._pending[threads] = [0, 0.0]
        if threads == 2 and cpu_seconds is not None and seconds >= MIN_TIMED_S:
            self.cpus_of_two = cpu_seconds / seconds
