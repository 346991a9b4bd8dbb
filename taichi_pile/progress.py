"""A one-line progress bar on stderr for long runs (simulation, analysis, movie encoding)."""

import sys
import time

# the stream whose last line is a bar not ended yet (a bar left by an error): end_line() ends it
_open_line = None


def end_line() -> None:
    """End the line of a bar that was drawn and not closed (the run stopped on an error), so
    that the error that follows starts a line of its own."""
    global _open_line
    if _open_line is not None:
        _open_line.write("\n")
        _open_line.flush()
        _open_line = None


def _clock(seconds: float) -> str:
    if seconds != seconds or seconds == float("inf"):
        return "--:--"
    seconds = int(seconds)
    h, rest = divmod(seconds, 3600)
    m, s = divmod(rest, 60)
    return f"{h}:{m:02d}:{s:02d}" if h else f"{m:02d}:{s:02d}"


class ProgressBar:
    """Redraws at most every `interval` seconds; `update(done, extra)` with done in [0, total].

    unit: what `done` counts (e.g. "frames"); when given, the line also shows "done/total unit"
    and the rate in units per second.
    """

    def __init__(self, total: float, label: str = "", enabled: bool = True, interval: float = 0.5,
                 stream=None, width: int = 24, unit: str = ""):
        self.total = float(total)
        self.label = label
        self.unit = unit
        self.enabled = enabled
        self.interval = interval
        self.stream = stream or sys.stderr
        self.width = width
        self.start = time.perf_counter()
        self._last = -1e9
        self._drawn = False

    def update(self, done: float, extra: str = "", force: bool = False) -> None:
        if not self.enabled:
            return
        now = time.perf_counter()
        if not force and now - self._last < self.interval:
            return
        self._last = now
        frac = min(max(done / self.total, 0.0), 1.0) if self.total > 0 else 1.0
        elapsed = now - self.start
        eta = elapsed * (1 - frac) / frac if frac > 0 else float("inf")
        bar = "#" * int(frac * self.width)
        if self.unit:
            rate = done / max(elapsed, 1e-9)
            extra = f"{done:.0f}/{self.total:.0f} {self.unit} {rate:5.1f} {self.unit}/s {extra}".rstrip()
        line = (f"\r{self.label} [{bar:<{self.width}}] {100 * frac:5.1f}% {extra} "
                f"elapsed {_clock(elapsed)} ETA {_clock(eta)}")
        global _open_line
        self.stream.write(line)
        self.stream.flush()
        self._drawn = True
        _open_line = self.stream

    def close(self, extra: str = "") -> None:
        if self.enabled:
            global _open_line
            self.update(self.total, extra, force=True)
            self.stream.write("\n")
            self.stream.flush()
            _open_line = None
