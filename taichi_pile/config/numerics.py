"""What a run writes (snapshots, checkpoints, the movie) and how the engine runs it (the
integrator, capacities, the kernel mode)."""

from __future__ import annotations

import math
from dataclasses import dataclass

from .checks import boolean, fail, integer, one_of, positive

# The names a user may choose; what each means lives with the code that implements it
# (engine/integrator.py for the schemes and corrector tables, viz/colours.py for colourings).
INTEGRATORS = ("gear5",)
GEAR_CORRECTORS = ("velocity", "position")
COLOUR_MODES = ("order", "speed", "displacement", "contact_mode", "size", "fixed", "event", "stress",
                "photoelastic", "species")
KERNEL_MODES = ("auto", "serial", "parallel")


@dataclass(frozen=True)
class Output:
    """What a deposition run writes: snapshots every `snapshot_every` s of simulated time,
    a checkpoint (the exact state, to resume from) every `checkpoint_every` s of wall time,
    and (from the CLI) a movie in `movie_dir` at `fps`, coloured by `colour_by`."""

    snapshot_every: float = 0.05
    checkpoint_every: float = 60.0
    movie: bool = True
    movie_dir: str = "movies"
    fps: int = 30
    colour_by: str = "order"
    force_network: bool = False

    def validate(self, prefix: str = "output") -> None:
        positive(f"{prefix}.snapshot_every", self.snapshot_every)
        positive(f"{prefix}.checkpoint_every", self.checkpoint_every)
        if not math.isfinite(self.checkpoint_every):
            fail(f"{prefix}.checkpoint_every", f"must be a finite number of seconds, got {self.checkpoint_every!r}")
        boolean(f"{prefix}.movie", self.movie)
        boolean(f"{prefix}.force_network", self.force_network)
        if not isinstance(self.movie_dir, str) or not self.movie_dir.strip():
            fail(f"{prefix}.movie_dir", f"must be a directory name (a non-empty string), got {self.movie_dir!r}")
        integer(f"{prefix}.fps", self.fps, 1)
        one_of(f"{prefix}.colour_by", self.colour_by, COLOUR_MODES)


@dataclass(frozen=True)
class Numerics:
    """Capacities and kernel strategy.

    skin: Verlet skin (m) added to the contact distance for the neighbour list; the list is
    rebuilt when a disc has moved skin/2 (a disc far from all others: half its gap to the
    nearest, engine/grid.py). max_neighbours / max_contacts: per-disc capacity of
    the neighbour list and of the contact-history table (a full one raises, never drops).
    kernel_mode: "serial" runs many steps in one kernel launch (deterministic; from 1,000
    discs on, its two lanes run on two CPU threads where there are two, with the same numbers
    as on one); "parallel" launches a kernel of parallel loops a step (all of the CPU's
    threads, or a GPU); "auto" picks serial up to `parallel_above` discs on the CPU and
    parallel otherwise (and always parallel on a GPU). On a 2-core CPU the serial kernel's
    two lanes are the faster on the dense bed up to 50,000 discs and the parallel kernel from
    100,000 on (docs/ARCHITECTURE.md), hence the default; a machine with more cores gives the
    parallel kernel more threads and the lanes still two, and may want it lower.
    """

    skin: float = 0.004
    max_neighbours: int = 48
    max_contacts: int = 16
    kernel_mode: str = "auto"
    parallel_above: int = 100_000

    def validate(self, prefix: str = "numerics") -> None:
        positive(f"{prefix}.skin", self.skin)
        integer(f"{prefix}.parallel_above", self.parallel_above, 1)
        for name in ("max_neighbours", "max_contacts"):
            integer(f"{prefix}.{name}", getattr(self, name), 1)
            if getattr(self, name) > 1024:
                fail(f"{prefix}.{name}", f"must be at most 1024 (a disc touches at most 6 "
                     f"equal discs), got {getattr(self, name)}")
        one_of(f"{prefix}.kernel_mode", self.kernel_mode, KERNEL_MODES)

    def bytes_per_disc(self) -> int:
        """The engine's memory per disc of capacity (an upper estimate): the contact table
        (2 buffers x max_contacts slots of 53 bytes), the neighbour list (4 bytes an entry),
        the grid's cells (8 per disc, 8 bytes each), the disc state (about 450 bytes) and the
        scratch of its renumbering (engine/order.py, about 140 bytes)."""
        return 2 * self.max_contacts * 53 + 4 * self.max_neighbours + 64 + 590

