"""Error codes raised inside kernels and turned into exceptions on the host.

A kernel cannot raise; it records the first error (code, disc, value) in a small field and
the stepping loop stops. The host reads the record after each advance and raises one of the
exceptions below with a message that says which disc, why, and what to change.
"""


import taichi as ti

ERR_NONE = 0
ERR_NEIGHBOUR_OVERFLOW = 1
ERR_CONTACT_OVERFLOW = 2
ERR_STABILITY = 3
ERR_NON_FINITE = 4


class SimulationError(RuntimeError):
    """The simulation cannot go on; the message says which disc, why, and what to change."""


class CapacityError(SimulationError):
    """A fixed capacity (neighbour list or contact table) is full."""


class StabilityError(SimulationError):
    """A disc's contacts make the Gear scheme unstable at this time step (MODEL.md section 6)."""


@ti.data_oriented
class ErrorRecord:
    def __init__(self):
        self.code = ti.field(ti.i32, shape=())
        self.disc = ti.field(ti.i32, shape=())
        self.value = ti.field(ti.f64, shape=())

    @ti.func
    def raise_(self, code, disc, value):
        if self.code[None] == ERR_NONE:  # keep the first error
            self.code[None] = code
            self.disc[None] = disc
            self.value[None] = value

    def read(self) -> tuple[int, int, float]:
        return int(self.code[None]), int(self.disc[None]), float(self.value[None])

    def clear(self) -> None:
        self.code[None] = ERR_NONE
