"""The time-step check of what is added to a world after its configuration was checked: the
masses of discs given to add_discs and the materials of walls given to add_wall go through the
stability test that the configuration's own sizes went through (laws.time_step_problem)."""

from .. import laws


class TimeStepCheck:
    """The world's lightest and heaviest moving disc, whether it holds glued discs, and its
    wall materials; refuses (ValueError naming the argument) what makes dt unstable."""

    def __init__(self, cfg):
        self.cfg = cfg
        self.disc_sizes = None  # ((radius, mass) of the lightest moving disc, of the heaviest)
        self.has_glued = False
        self.wall_materials: list = []  # the distinct wall materials, in the order added

    def note_discs(self, arrays: dict, key: str) -> None:
        """Take the new discs' smallest and largest mass into the world's and refuse them (a
        ValueError naming `key`) if dt is then unstable or unresolved for one of their contacts,
        as the configuration's check refuses its own sizes."""
        moving = arrays["frozen"] == 0
        self.has_glued = self.has_glued or not moving.all()
        if not moving.any():
            return
        r, m = arrays["radii"][moving], arrays["masses"][moving]
        small, big = (float(r[m.argmin()]), float(m.min())), (float(r[m.argmax()]), float(m.max()))
        before = self.disc_sizes
        if before is not None:
            small, big = min(before[0], small, key=lambda d: d[1]), max(before[1], big, key=lambda d: d[1])
        self.disc_sizes = (small, big)
        try:
            self.check(key)
        except ValueError:
            self.disc_sizes = before
            raise

    def check(self, key: str, extra_fixed: tuple = ()) -> None:
        """Refuse (ValueError naming `key`) a world whose discs, floor and walls (and the
        materials `extra_fixed` about to be added) make dt unstable or unresolved for one contact."""
        if self.disc_sizes is None:
            return
        cfg = self.cfg
        glued = (cfg.material,) if self.has_glued else ()  # a glued disc: the discs' material, infinite mass
        fixed = (cfg.floor_material, *glued, *self.wall_materials, *extra_fixed)
        rep = laws.worst_report([laws.discs_time_step_report(mat, fixed, cfg.dt, cfg.rotation, *self.disc_sizes,
                                                             laws.impact_speed(cfg)) for mat in cfg.pair_materials])
        why = laws.time_step_problem(rep)
        if why:
            raise ValueError(f"{key}: with discs of {self.disc_sizes[0][1]:.3g} to {self.disc_sizes[1][1]:.3g} kg, "
                             f"dt = {cfg.dt:g} s is refused: {why}; the shortest collision time is "
                             f"{rep.collision_time:.4e} s and the largest dt allowed is {rep.dt_max:.3e} s")
