"""The formulas and laws of laws.py compiled as Taichi funcs: the one place the engine turns
them into kernel code (forces.py and placement.py call them from here)."""


import taichi as ti

from .. import laws

reduced_mass = ti.func(laws.reduced_mass)
normal_damping = ti.func(laws.normal_damping)
paper_tangential_damping = ti.func(laws.paper_tangential_damping)
static_damping = ti.func(laws.static_damping)
rotation_damping = ti.func(laws.rotation_damping)
effective_radius = ti.func(laws.effective_radius)
rolling_inertia = ti.func(laws.rolling_inertia)
hooke_normal = ti.func(laws.hooke_normal)
hertz_scaled = ti.func(laws.hertz_scaled)
contact_radius = ti.func(laws.contact_radius)
mindlin_scaled = ti.func(laws.mindlin_scaled)
stick_slip = ti.func(laws.stick_slip)
coulomb_spring = ti.func(laws.coulomb_spring)
rolling_constant = ti.func(laws.rolling_constant)
rolling_elastic_plastic = ti.func(laws.rolling_elastic_plastic)
rolling_stiffness = ti.func(laws.rolling_stiffness)
rolling_damping = ti.func(laws.rolling_damping)
