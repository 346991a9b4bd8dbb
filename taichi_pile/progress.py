"""A one-line progress bar on stderr for long runs (simulation, analysis, movie encoding), and
the one-line form of the package's warnings (`taichi-pile: warning: ...`)."""

import os
import sys
import time
import warnings

# the stream whose last line is a bar not ended yet: a warning starts a new line, and
# end_line() ends it (a bar left by an error)
_open_line = None
_PACKAGE = os.path.dirname(os.path.abspath(__file__)) + os.sep


def end_line() -> None:
    """End the line of a bar that was drawn and not closed (the run stopped on an error), so
    that the error that follows starts a line of its own."""
    global _open_line
    if _open_line is not None:
        _open_line.write("\n")
        _open_line.flush()
        _open_line = None


def clock(seconds: float) -> str:
    """h:mm:ss or mm:ss; --:-- for an unknown time."""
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
        # the first two percent hold the kernels' compilation: an ETA from them would be hours
        eta = elapsed * (1 - frac) / frac if frac >= 0.02 else float("inf")
        bar = "#" * int(frac * self.width)
        if self.unit:
            rate = done / max(elapsed, 1e-9)
            extra = f"{done:.0f}/{self.total:.0f} {self.unit} {rate:5.1f} {self.unit}/s {extra}".rstrip()
        line = (f"\r{self.label} [{bar:<{self.width}}] {100 * frac:5.1f}% {extra} "
                f"elapsed {clock(elapsed)} ETA {clock(eta)}")
        self.stream.write(line)
        self.stream.flush()
        self._drawn = True
        global _open_line
        _open_line = self.stream

    def close(self, extra: str = "") -> None:
        global _open_line
        if self.enabled:
            self.update(self.total, extra, force=True)
            self.stream.write("\n")
            self.stream.flush()
            _open_line = None


def _raised_here() -> bool:
    """Whether the warning being shown was raised by code of this package: the first frame
    outside the warnings module (warnings.warn itself has none) is the one that called it."""
    frame = sys._getframe(2)
    while frame is not None and frame.f_code.co_filename.endswith(("warnings.py", __file__)):
        frame = frame.f_back
    return frame is not None and os.path.abspath(frame.f_code.co_filename).startswith(_PACKAGE)


def one_line(message, category=None) -> str:
    """A warning as the package shows it: one line, no source file or line number."""
    text = " ".join(str(message).split())
    return ("\n" if _open_line is not None else "") + f"taichi-pile: warning: {text}\n"


def install_warning_format() -> None:
    """Show the package's warnings (those raised in taichi_pile, and StabilityWarning) as
    `taichi-pile: warning: ...` on one line, without the source file a user cannot act on;
    other libraries' warnings keep their own form. Installed once, by `import taichi_pile`."""
    previous = warnings.formatwarning
    if getattr(previous, "_taichi_pile", False):
        return

    def formatwarning(message, category, filename, lineno, line=None):
        if category.__name__ == "StabilityWarning" or _raised_here():
            return one_line(message, category)
        return previous(message, category, filename, lineno, line)

    formatwarning._taichi_pile = True
    warnings.formatwarning = formatwarning

