"""A snapshot's contact records given back to the discs of a world (Simulation.restore_contacts),
so that a loaded pile's static springs go on loaded."""

import numpy as np
import taichi as ti

from .contacts import DYNAMIC, STATIC
from .errors import CapacityError


@ti.data_oriented
class ContactRestore:
    def __init__(self, discs, table):
        self.discs, self.table = discs, table

    def restore(self, contacts) -> None:
        """Give the discs the contact records of a snapshot (tp.Contacts: owner i, partner j,
        static, delta_t, forces), e.g. a pile's final state loaded with add_discs, so that its
        static springs go on loaded. What a snapshot does not store starts at 0: the
        previous-step v_t (it only feeds the sign-reversal test of a dynamic contact at the
        first step) and the elastic-plastic rolling spring."""
        i = np.asarray(contacts.i, dtype=np.int32)
        if len(i) == 0:
            return
        n = self.discs.count
        if i.min() < 0 or i.max() >= n:
            raise ValueError(f"contacts: owners must be discs of this world (0..{n - 1})")
        # ids to slots (order.py); a record belongs to the disc of the smaller slot, and reads
        # the same from either side (but for the rolling spring, which a snapshot does not hold)
        j = np.asarray(contacts.j, dtype=np.int32)
        slot_of = self.discs.slot_of.to_numpy()[:n]
        slot_i = slot_of[i]
        slot_j = np.where((j >= 0) & (j < n), slot_of[np.clip(j, 0, n - 1)], j)
        swap = (slot_j >= 0) & (slot_j < slot_i)
        i = np.ascontiguousarray(np.where(swap, slot_j, slot_i), dtype=np.int32)  # the kernel takes C order
        j = np.ascontiguousarray(np.where(swap, slot_i, slot_j), dtype=np.int32)
        added = np.bincount(i, minlength=n).astype(np.int32)
        live = self.table.count.to_numpy()[int(self.table.parity[None]), :n]
        if (added + live).max() > self.table.max_contacts:
            k = int((added + live).argmax())
            raise CapacityError(f"contacts: disc {int(self.discs.id_of[k])} would have {int(added[k] + live[k])} records ({int(added[k])} "
                                f"given, {int(live[k])} live), more than numerics.max_contacts = {self.table.max_contacts}")
        f64 = np.float64
        self._kernel_restore_contacts(
            added, i, j,
            np.where(np.asarray(contacts.static), STATIC, DYNAMIC).astype(np.int32),
            np.ascontiguousarray(contacts.delta_t, dtype=f64), np.ascontiguousarray(contacts.normal_force, dtype=f64),
            np.ascontiguousarray(contacts.tangential_force, dtype=f64), np.ascontiguousarray(contacts.overlap, dtype=f64))

    @ti.kernel
    def _kernel_restore_contacts(self, added: ti.types.ndarray(), owner: ti.types.ndarray(), partner: ti.types.ndarray(),
                                 mode: ti.types.ndarray(), delta_t: ti.types.ndarray(),
                                 f_n: ti.types.ndarray(), f_t: ti.types.ndarray(), overlap: ti.types.ndarray()):
        # the records go to the other buffer, packed as a force evaluation packs them: each
        # disc's live records, then room for the snapshot's, written in its order; that buffer
        # then becomes the current one
        t = self.table
        p = t.parity[None]
        b = 1 - p
        t.record[None] = 1  # the snapshot's forces, as a recorded step left them
        n = self.discs.n[None]
        ti.loop_config(serialize=True)
        for i in range(n):
            t.begin(b, i, 0)
            for q in range(t.count[p, i]):
                t.copy(p, t.slot(p, i, q), b, t.slot(b, i, q))
            t.count[b, i] = t.count[p, i] + added[i]  # the room the next disc's records start after
        for i in range(n):
            t.count[b, i] -= added[i]
        ti.loop_config(serialize=True)  # slots in the snapshot's order
        for k in range(owner.shape[0]):
            i = owner[k]
            q = t.count[b, i]
            t.write(b, i, q, partner[k], mode[k], delta_t[k], 0.0, ti.Vector([-1.0, 0.0]), True, 0.0,
                    f_n[k], f_t[k], overlap[k])
            t.count[b, i] = q + 1
        t.parity[None] = b
