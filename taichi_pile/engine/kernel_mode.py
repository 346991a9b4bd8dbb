"""Which kernel steps a world, and what the compiled kernels depend on. numerics.kernel_mode
"auto" is resolved by the number of discs and the arch alone, never by timing the machine
(stepper.py runs either kernel)."""

from . import runtime

# The parallel kernel's blocks of discs (grid.py) on the CPU: about BLOCKS of them, for
# threads that finish at nearly the same time, but at least BLOCK_MIN discs each, so that few
# pairs cross two blocks (those are evaluated twice). On a GPU each disc is a block of its own
# (full lists: one thread a disc).
BLOCKS = 32
BLOCK_MIN = 1024
# Taichi's CPU runtime (1.7) gives a thread its loop's iterations 512 at a time, whatever
# loop_config says: a loop of 64 iterations runs on one thread. So the block loop spreads each
# block over SPREAD iterations, the first of which runs it, and threads take blocks one by one.
SPREAD = 512


def blocks_for(arch: str, capacity: int) -> tuple[int, int]:
    """(smallest block, most blocks) of the parallel lists (NeighbourGrid's `blocks`)."""
    return (BLOCK_MIN, BLOCKS) if arch == "cpu" else (1, max(1, capacity))


def kernel_mode_for(cfg, capacity: int, arch: str) -> str:
    """numerics.kernel_mode with "auto" resolved: serial on the CPU up to parallel_above discs."""
    num = cfg.numerics
    if num.kernel_mode != "auto":
        return num.kernel_mode
    return "serial" if (arch == "cpu" and capacity <= num.parallel_above) else "parallel"


def structure(cfg, capacity: int, arch: str | None = None) -> dict:
    """What the compiled kernels depend on: two Simulations with equal structure can share a
    reset() instead of a recompilation (the tests' pool of worlds is keyed by it)."""
    arch = arch or runtime.current_arch() or "cpu"
    return {"capacity": capacity, "rotation": cfg.rotation, "kernel_mode": kernel_mode_for(cfg, capacity, arch),
            "max_contacts": cfg.numerics.max_contacts, "max_neighbours": cfg.numerics.max_neighbours,
            "periodic": cfg.domain.periodic_x > 0, "hertz": uses_hertz(cfg),
            "species": cfg.n_species > 1}


def uses_hertz(cfg) -> bool:
    """Whether any material of cfg (the discs', the floor's, a wall's or a container's) has the
    Hertzian normal law: the kernels then hold its code (forces.Materials)."""
    walls = (w.material.resolve(cfg.material) for w in cfg.all_walls)
    return any(m.normal == "hertz" for m in (cfg.material, *cfg.pair_materials, cfg.floor_material, *walls))
