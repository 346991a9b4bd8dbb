"""Error codes raised inside kernels and turned into exceptions on the host.

A kernel cannot raise; it records the first error (code, disc, value) in a small field and
the stepping loop stops. The host reads the record after each advance and raises one of the
exceptions below with a message that says which disc, why, and what to change.
"""


import taichi as ti

from ..laws import C_REFUSE, C_WARN

ERR_NONE = 0
ERR_NEIGHBOUR_OVERFLOW = 1
ERR_CONTACT_OVERFLOW = 2
ERR_STABILITY = 3
ERR_NON_FINITE = 4
ERR_WALL_OVERFLOW = 5
ERR_LANES_STALLED = 6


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
        self.claims = ti.field(ti.i32, shape=())  # errors seen since the last clear

    @ti.func
    def record(self, code, disc, value):
        """Keep (code, disc, value) unless an earlier error is kept already. The first thread
        to claim the record writes all three, so disc and value always belong together."""
        if ti.atomic_add(self.claims[None], 1) == 0:
            self.code[None] = code
            self.disc[None] = disc
            self.value[None] = value

    def read(self) -> tuple[int, int, float]:
        return int(self.code[None]), int(self.disc[None]), float(self.value[None])

    def clear(self) -> None:
        self.code[None] = ERR_NONE
        self.claims[None] = 0


def kernel_error(code: int, disc: int, value: float, *, where: str, n_static: int, dt: float,
                 rotation: bool, max_neighbours: int, max_contacts: int) -> SimulationError:
    """The exception for a recorded kernel error: which disc, why, and what to change."""
    if code == ERR_STABILITY:
        return StabilityError(
            f"disc {disc} {where}: stability index C = {value:.3f} > {C_REFUSE} from its "
            f"{n_static} static contacts (dt * sum of (gamma_t + gamma_n) / m"
            f"{' + rotation terms' if rotation else ''}); the Gear scheme is unstable there. "
            f"Use a smaller dt (about {dt * C_WARN / value:.2e} s keeps C below {C_WARN}), "
            f"a smaller gamma_t{', or rotation = false' if rotation else ''}."
        )
    if code == ERR_NEIGHBOUR_OVERFLOW:
        return CapacityError(
            f"disc {disc} {where}: its neighbour list is full ({max_neighbours} "
            f"entries, it needs at least {int(value)}); set numerics.max_neighbours higher "
            f"or numerics.skin smaller"
        )
    if code == ERR_CONTACT_OVERFLOW:
        return CapacityError(
            f"disc {disc} {where}: it has {int(value)} contacts to record but its "
            f"contact-history table holds {max_contacts}; set numerics.max_contacts higher"
        )
    if code == ERR_WALL_OVERFLOW:
        return CapacityError(
            f"disc {disc} {where}: {int(value)} wall segments lie within its radius plus the "
            f"skin, more than the {value - 1:.0f} a disc can list; use fewer, longer segments "
            f"(a drum of fewer sides) or a smaller numerics.skin"
        )
    if code == ERR_NON_FINITE:
        return SimulationError(
            f"disc {disc} {where}: its position is no longer finite (y = {value}); the "
            f"integration blew up: lower dt, or check the materials (stiffness, damping) and the "
            f"discs' initial state"
        )
    if code == ERR_LANES_STALLED:
        return SimulationError(
            f"{where}: the serial kernel's two lanes did not meet (meeting {int(value)} of the launch): "
            f"Taichi's runtime did not run them side by side, and the state is left mid-step. "
            f"Start again with Simulation.lane_threads = 1 (one thread, the same numbers) or "
            f"numerics.kernel_mode = \"parallel\""
        )
    return SimulationError(f"unknown kernel error {code} for disc {disc} {where}")
