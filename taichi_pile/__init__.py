"""taichi-pile: 2D granular deposition with the stick-slip contact model, in Taichi.

The public API (see README.md):

    import taichi_pile as tp
    cfg = tp.Config()                 # the paper's polydisperse run
    sim = tp.Simulation(cfg); sim.add_disc(...); sim.advance(1000); snap = sim.snapshot()
    run = tp.deposit(cfg, out="runs/paper"); run = tp.load_run("runs/paper")
    tp.render(snap); tp.render(run); tp.write_movie(run, "movies/paper.mp4")
    sim = tp.Simulation.from_run(run)  # a run's final pile, contacts kept, to go on with

`import taichi_pile` never initialises Taichi (tp.init or the first Simulation does).
"""

import os
from importlib import import_module

# Taichi prints a banner when it is imported (below, by the renderer); a library prints nothing
# it was not asked for (Taichi's version is in every run's manifest). A user's own setting wins.
os.environ.setdefault("ENABLE_TAICHI_HEADER_PRINT", "false")

from .config import Config, ConfigError, StabilityWarning  # noqa: E402
from .io.rundir import Run, load_run  # noqa: E402
from .io.snapshot import Contacts, RunError, Snapshot  # noqa: E402
from .progress import install_warning_format  # noqa: E402

# bound eagerly: importing the submodule `render` would otherwise shadow the function
from .viz.render import render  # noqa: E402  (imports Taichi, does not initialise it)

__version__ = "0.1.0"

_LAZY = {
    "init": ("engine.runtime", "init"),
    "Simulation": ("engine.simulation", "Simulation"),
    "SimulationError": ("engine.errors", "SimulationError"),
    "StabilityError": ("engine.errors", "StabilityError"),
    "CapacityError": ("engine.errors", "CapacityError"),
    "deposit": ("experiments.deposition", "deposit"),
    "DropPointBlocked": ("experiments.deposition", "DropPointBlocked"),
    "export": ("io.export", "export"),
    "write_movie": ("viz.movie", "write_movie"),
    "write_still": ("viz.movie", "write_still"),
    "analysis": ("analysis", None),
    "plots": ("viz.figures", None),
}

__all__ = [
    "Config", "ConfigError", "StabilityWarning", "Contacts", "Run", "RunError", "Snapshot",
    "load_run", "render", *_LAZY,
]

# the package's warnings as one line each: `taichi-pile: warning: ...` (progress.py)
install_warning_format()


def __dir__():
    # the lazy names too, so that tab completion and dir(tp) show the whole API
    return sorted(set(globals()) | set(__all__))


def __getattr__(name):
    if name not in _LAZY:
        raise AttributeError(f"module 'taichi_pile' has no attribute {name!r}")
    module_name, attr = _LAZY[name]
    module = import_module(f".{module_name}", __name__)
    value = module if attr is None else getattr(module, attr)
    globals()[name] = value
    return value
