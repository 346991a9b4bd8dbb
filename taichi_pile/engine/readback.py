"""What a snapshot holds of the discs and their contacts, read back in one kernel launch.

A launch from Python costs some 0.3 ms whatever it moves, and reading each field with its own
to_numpy took 14 of them: 6 ms a snapshot, most of what a deposition's frames cost on its
stepping path. One kernel copies the live rows into preallocated arrays instead; any
arithmetic (velocities from the Gear values, masks) is done in numpy, so the numbers are those
of the fields bit for bit.
"""

import numpy as np
import taichi as ti

from .contacts import STATIC

# the columns of the discs' array
X, Y, R1X, R1Y, PHI, R1PHI, RADIUS, MASS, FX, FY, FROZEN, SPECIES = range(12)
DISC_COLUMNS = 12
# the columns of the records' float and integer arrays
FN, FT, OVERLAP, DELTA_T = range(4)
PARTNER, MODE = range(2)


@ti.data_oriented
class Readback:
    def __init__(self, discs, table):
        self.discs, self.table = discs, table

    def read(self, n: int, dt: float) -> tuple[dict, dict]:
        """(the discs' arrays, the contact records' arrays) of the first n discs, as
        DiscState and ContactTable describe them."""
        m = self.table.max_contacts
        disc = np.empty((n, DISC_COLUMNS), dtype=np.float64)
        count = np.empty(n, dtype=np.int32)
        rec_f = np.empty((n, m, 4), dtype=np.float64)
        rec_i = np.empty((n, m, 2), dtype=np.int32)
        if n:
            self._kernel_read(n, disc, count, rec_f, rec_i)
        discs = {
            "position": disc[:, [X, Y]],
            "velocity": disc[:, [R1X, R1Y]] / dt,
            "angle": disc[:, PHI].copy(),
            "omega": disc[:, R1PHI] / dt,
            "radius": disc[:, RADIUS].copy(),
            "mass": disc[:, MASS].copy(),
            "force": disc[:, [FX, FY]],
            "frozen": disc[:, FROZEN] != 0.0,
            "species": disc[:, SPECIES].astype(np.int32),
        }
        owner = np.repeat(np.arange(n, dtype=np.int32), count)
        # each record's place among its owner's: 0, 1, ..., count - 1 for every owner in turn
        slot = np.arange(len(owner), dtype=np.int64) - np.repeat(np.cumsum(count, dtype=np.int64) - count, count)
        f, i = rec_f[owner, slot], rec_i[owner, slot]
        partner = i[:, PARTNER].copy()
        # a record belongs to the disc of the smaller slot; a snapshot names the smaller id
        # first, as it always did (both sides read the same: see order.py)
        swap = (partner >= 0) & (partner < owner)
        owner, partner = np.where(swap, partner, owner), np.where(swap, owner, partner)
        order = np.argsort(owner, kind="stable")
        f, i, owner, partner = f[order], i[order], owner[order], partner[order]
        contacts = {
            "i": owner.astype(np.int32),
            "j": partner,
            "normal_force": f[:, FN].copy(),
            "tangential_force": f[:, FT].copy(),
            "overlap": f[:, OVERLAP].copy(),
            "static": i[:, MODE] == STATIC,
            "delta_t": f[:, DELTA_T].copy(),
        }
        return discs, contacts

    @ti.kernel
    def _kernel_read(self, n: ti.i32, disc: ti.types.ndarray(), count: ti.types.ndarray(),
                     rec_f: ti.types.ndarray(), rec_i: ti.types.ndarray()):
        d, t = self.discs, self.table
        p = t.parity[None]
        for s in range(n):  # slot s holds disc id_of[s] (order.py): row k of the arrays
            k = d.id_of[s]
            g = d.gear[s]
            disc[k, X], disc[k, Y], disc[k, R1X], disc[k, R1Y] = g[0, 0], g[0, 1], g[1, 0], g[1, 1]
            disc[k, PHI], disc[k, R1PHI] = d.gear_phi[s][0, 0], d.gear_phi[s][1, 0]
            disc[k, RADIUS], disc[k, MASS] = d.radius[s], d.mass[s]
            disc[k, FX], disc[k, FY] = d.force[0, s][0], d.force[0, s][1]  # row 0: the total
            disc[k, FROZEN] = ti.cast(d.frozen[s], ti.f64)
            disc[k, SPECIES] = 0.0
            if ti.static(d.has_species):
                disc[k, SPECIES] = ti.cast(d.species[s], ti.f64)
            c = t.count[p, s]
            count[k] = c
            for q in range(c):
                r = t.slot(p, s, q)
                rec_f[k, q, FN] = t.normal_force[p, r]
                rec_f[k, q, FT] = t.tangential_force[p, r]
                rec_f[k, q, OVERLAP] = t.overlap[p, r]
                rec_f[k, q, DELTA_T] = t.history[p, r][0]
                j = t.partner[p, r]
                rec_i[k, q, PARTNER] = ti.select(j >= 0, d.id_of[ti.max(j, 0)], j)
                rec_i[k, q, MODE] = ti.cast(t.mode[p, r], ti.i32)
