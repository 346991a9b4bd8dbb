"""Questions a run asks the world between steps, each one kernel over the discs: how many
contacts, which disc a new one would overlap, the kinetic energy, whether all are at rest."""

import taichi as ti


@ti.data_oriented
class Queries:
    def __init__(self, capacity: int, discs, table, grid, stepper, kernel_mode: str, rotation: bool):
        self.discs, self.table, self.grid, self.stepper = discs, table, grid, stepper
        self.kernel_mode, self.rotation = kernel_mode, rotation
        self.touching = ti.field(ti.i32, shape=capacity)  # scratch of all_at_rest

    def contact_count(self) -> int:
        """How many contacts (disc-disc, disc-floor, disc-wall) are live now; cheap."""
        return int(self._kernel_contact_count()) if self.discs.count else 0

    @ti.kernel
    def _kernel_contact_count(self) -> ti.i32:
        total = 0
        p = self.table.parity[None]
        for i in range(self.discs.n[None]):
            total += self.table.count[p, i]
        return total

    def overlapping_disc(self, position, radius: float) -> int:
        """The newest disc (the highest id) that a disc of `radius` at `position` would
        overlap, or -1 if there is none."""
        if self.discs.count == 0:
            return -1
        return int(self._kernel_overlapping_disc(float(position[0]), float(position[1]), float(radius)))

    @ti.kernel
    def _kernel_overlapping_disc(self, x: ti.f64, y: ti.f64, r: ti.f64) -> ti.i32:
        hit = -1
        ti.loop_config(serialize=ti.static(self.kernel_mode == "serial"))
        for j in range(self.discs.n[None]):
            d = self.grid.separation(ti.Vector([x, y]), self.discs.position(j))
            reach = r + self.discs.radius[j]
            if d.dot(d) < reach * reach:
                ti.atomic_max(hit, self.discs.id_of[j])
        return hit

    def kinetic_energy(self) -> float:
        """Total kinetic energy (J), translational plus rotational."""
        return float(self._kernel_kinetic_energy()) if self.discs.count else 0.0

    @ti.func
    def _energy(self, i, dt):
        v = self.discs.velocity(i, dt)
        e = 0.5 * self.discs.mass[i] * v.dot(v)
        if ti.static(self.rotation):
            w = self.discs.omega(i, dt)
            e += 0.5 * self.discs.inertia[i] * w * w
        return e

    @ti.kernel
    def _kernel_kinetic_energy(self) -> ti.f64:
        dt = self.stepper.dt[None]
        e = 0.0
        for i in range(self.discs.n[None]):
            e += self._energy(i, dt)
        return e

    def all_at_rest(self, energy_limit: float) -> bool:
        """True if every disc is at rest (docs/MODEL.md section 7): each has at least one
        contact (the floor, a wall or a disc, from the records of the last force evaluation)
        and a kinetic energy below energy_limit (J). A record is kept by one of its discs, and
        marks both as touching: O(N + contacts)."""
        return self.discs.count > 0 and bool(self._kernel_all_at_rest(float(energy_limit)))

    @ti.kernel
    def _kernel_all_at_rest(self, energy_limit: ti.f64) -> ti.i32:
        dt = self.stepper.dt[None]
        p = self.table.parity[None]
        n = self.discs.n[None]
        for i in range(n):
            self.touching[i] = 0
        for k in range(n):
            for q in range(self.table.count[p, k]):
                self.touching[k] = 1
                j = self.table.partner[p, self.table.slot(p, k, q)]
                if j >= 0:
                    self.touching[j] = 1
        moving = 0
        for i in range(n):
            if (self._energy(i, dt) >= energy_limit or self.touching[i] == 0) and self.discs.frozen[i] == 0:
                moving += 1
        return 1 if moving == 0 else 0
