"""The time series of a run: one row a snapshot, written to RUN_DIR/timeseries.csv.

COLUMNS (name, unit, label) are the names of the public API (`Run.timeseries`, DESIGN.md):

    time               s     simulated time of the snapshot
    n_discs                  discs in the world
    kinetic_energy     J     translational and rotational
    potential_energy   J     -sum m g . x (zero at the origin; with the default gravity m g y)
    height             m     the pile's height (the angle-of-repose fit's)
    width              m     the pile's width (its discs' leftmost to rightmost edge)
    angle_left/right   deg   angle of repose of each flank
    packing                  packing fraction of the pile's core (no void analysis)
    coordination             mean disc-disc contacts of the pile's discs
    contacts                 live contacts (floor and walls included)
    static_fraction          static share of the disc-disc contacts
    max_overlap_ratio        largest overlap / the smaller radius of its pair (the disc's own
                             radius for the floor and walls), in this snapshot
    events                   counted events (COUNTED_KINDS, merged as in analysis.json) that
                             have started up to this snapshot

The deposition hands every frame to a TimeseriesRecorder as it writes it (in the frame-writer
helper process where there is one, so the stepping does not wait for the analysis); `analyze`
writes the file for a run that has none (`write_timeseries`). Rows are appended one line at a
time and flushed: an interrupted run's file ends with complete rows (a reader drops a last
line without its newline), and a resumed run first cuts it back to the rows of the frames
its checkpoint lists, so no row is written twice.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ..io.atomic import WRITE_ERRNOS, write_failure, write_text_atomic
from ..io.rundir import TIMESERIES
from ..io.snapshot import RunError, Snapshot
from .contacts import contact_modes, coordination
from .context import PileContext
from .events import COUNTED_KINDS, EventMerger, EventTracker
from .packing import packing
from .repose import fit_angle_of_repose

FILE = TIMESERIES  # RUN_DIR/timeseries.csv (io/rundir.py records its digest)
COLUMNS: tuple[tuple[str, str, str], ...] = (
    ("time", "s", "time"),
    ("n_discs", "", "discs"),
    ("kinetic_energy", "J", "kinetic energy"),
    ("potential_energy", "J", "potential energy"),
    ("height", "m", "pile height"),
    ("width", "m", "pile width"),
    ("angle_left", "deg", "angle of repose, left"),
    ("angle_right", "deg", "angle of repose, right"),
    ("packing", "", "packing fraction (core)"),
    ("coordination", "", "mean coordination (pile)"),
    ("contacts", "", "contacts"),
    ("static_fraction", "", "static contacts (disc-disc)"),
    ("max_overlap_ratio", "", "largest overlap / smaller radius"),
    ("events", "", "events so far"),
)
NAMES = tuple(c[0] for c in COLUMNS)
HEADER = ",".join(NAMES) + "\n"


def max_overlap_ratio(snap: Snapshot) -> float:
    """The largest overlap of the snapshot's contacts over the smaller radius of the pair."""
    c = snap.contacts
    if len(c) == 0:
        return 0.0
    r_i = snap.radius[c.i.astype(np.int64)]
    j = c.j.astype(np.int64)
    r_j = np.where(j >= 0, snap.radius[np.maximum(j, 0)], r_i)
    return float(np.max(np.asarray(c.overlap, float) / np.minimum(r_i, r_j)))


# the packing's pixel, in smallest pile radii: coarser than the analysis' (1/10) so that a row
# stays cheap (the fraction of a settled core differs in the fourth digit, docs/ARCHITECTURE.md)
PACKING_PIXEL = 0.25


def row(snap: Snapshot, gravity=(0.0, -9.81), events: int = 0, ctx: PileContext | None = None) -> dict[str, float]:
    """The columns of one snapshot (events: the count so far, which needs the series; ctx:
    the snapshot's PileContext if made already)."""
    ctx = PileContext.of(snap) if ctx is None else ctx
    pile = ctx.pile
    fit = fit_angle_of_repose(snap, ctx=ctx)
    p = snap.position.astype(float)
    r = snap.radius.astype(float)
    m = snap.mass.astype(float)
    g = np.asarray(gravity, dtype=float)
    return {
        "time": float(snap.time),
        "n_discs": snap.n_discs,
        "kinetic_energy": snap.kinetic_energy(),
        "potential_energy": float(-np.sum(m * (p @ g))) + 0.0,  # + 0.0: no "-0.0" for an empty world
        "height": fit.height,
        "width": float((p[pile, 0] + r[pile]).max() - (p[pile, 0] - r[pile]).min()) if pile.any() else math.nan,
        "angle_left": fit.left.angle,
        "angle_right": fit.right.angle,
        "packing": packing(snap, ctx=ctx, voids=False, pixel=PACKING_PIXEL * float(r[pile].min())).fraction
        if pile.any() else math.nan,
        "coordination": coordination(snap, ctx=ctx)["mean"],
        "contacts": len(snap.contacts),
        "static_fraction": contact_modes(snap)["static_fraction"],
        "max_overlap_ratio": max_overlap_ratio(snap),
        "events": events,
    }


def _line(values: dict[str, float]) -> str:
    # repr-exact floats (the file is data, not a table to read); NaN as "nan"
    return ",".join(str(int(values[n])) if n in ("n_discs", "contacts", "events") else repr(float(values[n]))
                    for n in NAMES) + "\n"


class TimeseriesRecorder:
    """Appends the row of each frame to `path` (RUN_DIR/timeseries.csv) as the frame is written.

    Called as recorder(frame_path, arrays) with a frame's arrays (Snapshot.npz_arrays): the
    frame writer's hook (io/rundir.py), in the helper process or in the run's own. keep: the
    rows already there to keep (a resumed run: the frames its checkpoint lists); their event
    state is rebuilt from those frames on disk (the same float32 arrays the rows were made
    of), so the events column goes on as if the run had never stopped.
    """

    def __init__(self, path: str | Path, gravity=(0.0, -9.81), keep: int = 0):
        self.path = Path(path)
        self.gravity = tuple(float(v) for v in gravity)
        self.keep = int(keep)
        self._started = False
        self._tracker = EventTracker()
        self._merger = EventMerger()
        self._events = 0

    def _start(self) -> None:
        """Write the header (a new run) or cut the file back to `keep` rows (a resume; with
        the file deleted, those rows are made again from their frames: the same rows, as the
        digest the checkpoint recorded says, io/rundir.py)."""
        self._started = True
        kept = read_lines(self.path)[:self.keep] if self.keep and self.path.exists() else None
        frames = self.path.parent / "frames"
        lines = []
        for k in range(self.keep):  # the event state at the checkpoint
            snap = Snapshot.from_npz(frames / f"{k:06d}.npz")
            if kept is None:
                lines.append(self.line(snap))
            else:
                self._count(snap)
        write_text_atomic(self.path, HEADER + "".join(lines if kept is None else kept))

    def _count(self, snap: Snapshot) -> int:
        new = self._tracker.add(snap)
        if new:
            started = self._merger.add(self._tracker.fi - 1, new)
            self._events += sum(e.kind in COUNTED_KINDS for e in started)
        return self._events

    def line(self, snap: Snapshot) -> str:
        """The CSV line of the next snapshot of the series (it counts its events)."""
        events = self._count(snap)  # the tracker's context of snap is the row's too
        return _line(row(snap, self.gravity, events, ctx=self._tracker.before))

    def __call__(self, frame_path, arrays) -> None:
        if not self._started:
            self._start()
        text = self.line(Snapshot.from_arrays(arrays))
        try:
            with open(self.path, "a") as fh:
                fh.write(text)
                fh.flush()
        except OSError as exc:  # a full disk...: named (a cut last line is dropped when read)
            if exc.errno in WRITE_ERRNOS:
                raise RunError(write_failure(self.path, exc)) from None
            raise


def read_lines(path: Path) -> list[str]:
    """The complete data lines of a timeseries.csv (the header and a cut last line dropped)."""
    lines = Path(path).read_text().splitlines(keepends=True)
    if lines and not lines[-1].endswith("\n"):
        lines.pop()  # the run stopped while writing it
    return lines[1:]


def write_timeseries(run, gravity=None, progress: bool = False) -> Path:
    """Write RUN_DIR/timeseries.csv from the run's frames, atomically (for a run made before
    runs wrote it as they went). Returns its path."""
    from ..progress import ProgressBar

    path = Path(run.path) / FILE
    rec = TimeseriesRecorder(path, run.config.gravity if gravity is None else gravity)
    bar = ProgressBar(len(run.snapshots), label="time series", enabled=progress, unit="frames")
    lines = []
    for k, snap in enumerate(run.snapshots):
        lines.append(rec.line(snap))
        bar.update(k + 1)
    bar.close()
    write_text_atomic(path, HEADER + "".join(lines))
    return path
