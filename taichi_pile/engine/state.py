"""Disc state: Taichi fields with a capacity fixed at start. Data only, no physics.

Each quantity is its own field (structure of arrays across quantities); within the Gear
state a disc's 5 x 2 matrix is stored contiguously (an array of matrices), since the predictor
and the corrector read and write all ten values of a disc at once.

Disc id k is the k-th disc added (its drop order); discs are only ever appended, so id k names
the same disc for the whole run and in every snapshot. The fields hold it at slot slot_of[k]
(id_of[slot] is the slot's id): a disc is added at the slot of its id, and the serial kernel
renumbers the slots in space from 1,000 discs on (order.py).

Gear state (MODEL.md section 5): gear[k] is a 5 x 2 matrix whose row q holds the scaled
derivative r_q = dt^q / q! d^q x / dt^q; gear_phi[k] is the same 5 x 1 for the angle.

The force sums (force, torque, stability_rate, n_static) have a row per lane of the serial
kernel (engine/lanes.py): each lane adds its pairs' shares into its own row, the corrector adds
the rows and leaves the total in row 0, which is what everything else reads.
"""


import taichi as ti

from .lanes import LANES


# the mass the contact laws use for a glued disc: reduced_mass(m, INFINITE_MASS) is m to the
# last bit or so, and no product of two masses overflows
INFINITE_MASS = 1e200


@ti.data_oriented
class DiscState:
    def __init__(self, capacity: int, species: bool = False):
        self.capacity = int(capacity)
        # a world of several species (config/species.py) keeps each disc's: an index in
        # cfg.species; a world of one has no such field (its kernels read none)
        self.has_species = species
        f64, i32 = ti.f64, ti.i32
        self.gear = ti.Matrix.field(5, 2, f64)
        self.gear_phi = ti.Matrix.field(5, 1, f64)
        self.radius = ti.field(f64)
        self.mass = ti.field(f64)
        self.inertia = ti.field(f64)
        self.force = ti.Vector.field(2, f64)  # contact force of the last evaluation ([0, k]: the total)
        self.torque = ti.field(f64)
        self.stability_rate = ti.field(f64)  # C_i m_i / dt: the sum over static contacts of gamma (section 6)
        self.n_static = ti.field(i32)
        self.x_build = ti.Vector.field(2, f64)  # position at the last neighbour-list build
        # a glued disc never moves and takes part in contacts; the laws see it as of infinite
        # mass (contact_mass = INFINITE_MASS), like a wall; everyone else's contact_mass is mass
        self.frozen = ti.field(i32)
        self.contact_mass = ti.field(f64)
        # the serial kernel renumbers the discs in space (order.py): disc id k (the k-th added,
        # what snapshots and errors name) is held at slot slot_of[k]; id_of[slot] is its id
        self.id_of = ti.field(i32)
        self.slot_of = ti.field(i32)
        for f in (self.gear, self.gear_phi, self.radius, self.mass, self.inertia, self.x_build,
                  self.frozen, self.contact_mass, self.id_of, self.slot_of):
            ti.root.dense(ti.i, self.capacity).place(f)
        if species:
            self.species = ti.field(i32)
            ti.root.dense(ti.i, self.capacity).place(self.species)
        for f in (self.force, self.torque, self.stability_rate, self.n_static):  # a row a lane
            ti.root.dense(ti.ij, (LANES, self.capacity)).place(f)
        self.count = 0  # live discs: the one count, kept on the host (read on every event)
        self.n = ti.field(i32, shape=())  # the kernels' copy of count, written with it

    @ti.func
    def position(self, i):
        return ti.Vector([self.gear[i][0, 0], self.gear[i][0, 1]])

    @ti.func
    def velocity(self, i, dt):
        return ti.Vector([self.gear[i][1, 0], self.gear[i][1, 1]]) / dt

    @ti.func
    def omega(self, i, dt):
        return self.gear_phi[i][1, 0] / dt
