"""The one place that initialises Taichi. Never called at import time."""

from __future__ import annotations

import contextlib
import io
import logging
import os

_state: dict = {"initialised": False, "arch": None, "precision": None, "provisional": False}
log = logging.getLogger("taichi_pile")

_ARCHES = ("cpu", "cuda", "gpu", "vulkan", "metal")


def init(arch: str = "cpu", precision: str = "f64", threads: int | None = None,
         offline_cache_dir: str | None = None, debug: bool = False) -> str:
    """Initialise Taichi once for this process and return the arch really used.

    arch: "cpu", "cuda", "gpu" (any GPU, falls back to the CPU), "vulkan", "metal".
    precision: "f64", the only one: every field and every local of the engine is float64, since
    f32 cannot hold a 1e-9 m step at 1 m (the parameter stays so that a script says what it
    needs). threads: CPU threads (default: all cores). Calling it again with the same
    arguments does nothing; with different ones it raises, since re-initialising Taichi
    invalidates every field of every Simulation.
    """
    if arch not in _ARCHES:
        raise ValueError(f"arch: must be one of {', '.join(_ARCHES)}; got {arch!r}")
    if precision != "f64":
        raise ValueError(f"precision: must be 'f64' (f32 cannot resolve a disc's step: 1e-9 m at "
                         f"1 m needs 1e-9 relative, f32 has 6e-8); got {precision!r}")
    if _state["initialised"] and _state["provisional"] and (arch, precision) != (_state["requested"], _state["precision"]):
        _reset()  # only the renderer ran, and it keeps no fields: safe to start again
    if _state["initialised"]:
        if (arch, precision) != (_state["requested"], _state["precision"]):
            raise RuntimeError(
                f"Taichi is already initialised with arch={_state['requested']}, "
                f"precision={_state['precision']}; one process runs one runtime"
            )
        return _state["arch"]
    import taichi as ti

    kwargs = dict(
        arch=getattr(ti, arch),
        default_fp=ti.f64,
        default_ip=ti.i32,
        debug=debug,
        log_level=ti.WARN,
    )
    if threads is not None:
        kwargs["cpu_max_num_threads"] = int(threads)
    cache = offline_cache_dir or os.environ.get("TAICHI_PILE_CACHE")
    if cache:
        kwargs["offline_cache"] = True
        kwargs["offline_cache_file_path"] = cache
    # ti.init prints "[Taichi] Starting on arch=..." with print(): a library says nothing the
    # user did not ask for (the arch used is returned, and recorded in every run's manifest)
    with contextlib.redirect_stdout(io.StringIO()):
        ti.init(**kwargs)
    used = str(ti.lang.impl.current_cfg().arch).split(".")[-1]
    used = "cpu" if used in ("x64", "arm64") else used
    if arch in ("cuda", "gpu", "vulkan", "metal") and used == "cpu":
        log.warning("arch=%s was requested but Taichi runs on the CPU", arch)
    _state.update(initialised=True, arch=used, requested=arch, precision=precision, provisional=False)
    return used


def ensure_init(arch: str | None = None) -> str:
    """Initialise with defaults unless Taichi is initialised already, and return the arch used.

    arch None is the renderer's call: it initialises the CPU provisionally, so that drawing a
    picture first does not fix the arch of the process; a later init() or Simulation that
    asks for another arch starts Taichi again (the renderer keeps no fields, so nothing is
    lost). A Simulation passes its cfg.arch and makes the choice final.
    """
    if _state["initialised"]:
        if arch is not None and _state["provisional"]:
            if arch != _state["requested"]:
                return init(arch=arch, precision=_state["precision"])
            _state["provisional"] = False
        return _state["arch"]
    used = init(arch=arch or "cpu")
    _state["provisional"] = arch is None
    return used


def is_initialised() -> bool:
    return bool(_state["initialised"])


def _reset() -> None:
    import taichi as ti

    ti.reset()
    _state.update(initialised=False, arch=None, precision=None, provisional=False)


def current_arch() -> str | None:
    return _state["arch"]


def cpu_threads() -> int:
    """The threads of Taichi's CPU pool (ti.init's cpu_max_num_threads)."""
    import taichi as ti

    return int(ti.lang.impl.current_cfg().cpu_max_num_threads)


def precision() -> str | None:
    return _state["precision"]
