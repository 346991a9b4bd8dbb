"""Checkpoints: the exact state of a Simulation in one .npz file, and back.

A checkpoint holds every Taichi field of the Simulation and of its parts (disc state with the
Gear matrices of position and angle, radius, mass, inertia; both buffers of the contact table
with partner, mode, delta_t, the previous v_t and in a small world the pair's damping, the
counts and the parity; the neighbour grid and lists with x_build and skin; the error record;
the running maxima of overlap and stability index; dt, gravity, corrector coefficients and
materials), each at its own dtype (floats in float64),
at the full capacity. Next to them: the Python-side state (step count, whether the stability
warning was given), the configuration as TOML text, the capacity and the kernel structure.
Restoring all of it makes the continuation bit-identical to a run that was never saved.

File layout (numpy .npz, written atomically): "format" = "taichi-pile-checkpoint",
"version" = 4 (since the step's own fields are the stepper's), "config_toml",
"capacity", "structure" (JSON), "python_state" (JSON), and one array per field named
"<part>.<attribute>", e.g. "discs.gear", "table.history", "stepper.max_c".
Extra arrays (e.g. a deposition's own state) may be stored next to them under names that
begin with "extra.".

The fields are found by walking the parts' attributes, so a field added to the engine is saved
without an edit here; loading refuses a file whose fields differ from the engine's, naming the
file. A checkpoint restored under a different kernel mode (saved on a GPU, loaded on a CPU)
rebuilds the neighbour lists at its first step, since the two modes keep different lists;
that continuation is exact in its physics but not bit-identical.
"""

from __future__ import annotations

import json
import tomllib
from pathlib import Path
from typing import Any

import numpy as np
from taichi.lang.field import Field

from ..io.atomic import write_atomic
from .field_pack import FieldPack
from ..io.snapshot import RunError, read_npz

FORMAT = "taichi-pile-checkpoint"
# 1: records and lists in fixed slots a disc; 2: packed (contacts.py, grid.py); 3: the force
# sums a row per lane and the lanes' split (lanes.py); 4: the step's fields (dt, gravity, the
# clock, the largest stability index) under "stepper.", the queries' scratch under "queries."
VERSION = 4
# the stepper's state that lives in Python attributes, not in fields
PYTHON_STATE = ("steps", "warned_c")
EXTRA = "extra."


class CheckpointError(RunError):
    """A checkpoint file is missing, foreign, of another version, or does not fit this engine."""


def _parts(sim) -> dict[str, Any]:
    """The objects whose Taichi fields make up a Simulation's state, by the prefix of their names."""
    return {"stepper": sim.stepper, "queries": sim.queries, "discs": sim.discs, "grid": sim.grid, "table": sim.table,
            "materials": sim.materials, "forces": sim.forces, "errors": sim.errors, "walls": sim.walls,
            "lanes": sim.lanes}


def _fields(sim) -> dict[str, Field]:
    return {f"{prefix}.{name}": value for prefix, part in _parts(sim).items()
            for name, value in vars(part).items() if isinstance(value, Field)}


def _pack(sim) -> FieldPack:
    """The one-launch reader and writer of sim's fields (compiled at its first use, then kept)."""
    if getattr(sim, "_field_pack", None) is None:
        sim._field_pack = FieldPack(_fields(sim))
    return sim._field_pack


def state_arrays(sim) -> dict[str, np.ndarray]:
    """Every field of `sim` as a numpy array, keyed "<part>.<attribute>"."""
    return _pack(sim).read()


def save(sim, path: str | Path, extra: dict[str, np.ndarray] | None = None) -> Path:
    """Write the exact state of `sim` to `path` (.npz, atomically); `extra` arrays are stored
    as "extra.<name>" (read them back with read_extra)."""
    path = Path(path)
    arrays: dict[str, Any] = {
        "format": np.str_(FORMAT),
        "version": np.int64(VERSION),
        "config_toml": np.str_(sim.cfg.to_toml()),
        "capacity": np.int64(sim.capacity),
        "structure": np.str_(json.dumps(sim.kernel_structure)),
        "python_state": np.str_(json.dumps({k: getattr(sim.stepper, k) for k in PYTHON_STATE})),
        **state_arrays(sim),
    }
    for name, value in (extra or {}).items():
        arrays[EXTRA + name] = np.asarray(value)
    write_atomic(path, lambda fh: np.savez_compressed(fh, **arrays), binary=True)
    return path


def _open(path: Path) -> dict[str, np.ndarray]:
    """All arrays of a checkpoint file, after checking its format and version."""
    if not path.exists():
        raise CheckpointError(f"{path}: no such checkpoint file")
    try:
        arrays = read_npz(path, "checkpoint (.npz)")  # truncated or corrupt: one line naming it
    except RunError as exc:
        raise CheckpointError(str(exc)) from None
    if "format" not in arrays or arrays["format"].shape != () or str(arrays["format"]) != FORMAT:
        raise CheckpointError(f"{path}: not a taichi-pile checkpoint (no format {FORMAT!r})")
    try:
        version = int(arrays.get("version", -1))
    except (TypeError, ValueError):
        version = -1
    if version != VERSION:
        raise CheckpointError(f"{path}: checkpoint format version {version}; this taichi-pile reads version {VERSION}")
    return arrays


def read_extra(path: str | Path) -> dict[str, np.ndarray]:
    """The extra arrays stored with a checkpoint (without the "extra." prefix)."""
    arrays = _open(Path(path))
    return {k[len(EXTRA):]: v for k, v in arrays.items() if k.startswith(EXTRA)}


def load(cls, path: str | Path):
    """A new Simulation (of class `cls`) in the exact state saved in `path`."""
    from ..config import Config, ConfigError

    path = Path(path)
    arrays = _open(path)
    try:
        cfg = Config.from_dict(tomllib.loads(str(arrays["config_toml"])))
        capacity = int(arrays["capacity"])
        saved_structure = json.loads(str(arrays["structure"]))
        python_state = json.loads(str(arrays["python_state"]))
        python_state = {key: python_state[key] for key in PYTHON_STATE}
        if not isinstance(saved_structure, dict):
            raise ValueError("structure is not a table")
    except ConfigError as exc:  # a ValueError too: first
        raise CheckpointError(f"{path}: its configuration is not valid here ({exc})") from None
    except (KeyError, ValueError, TypeError, tomllib.TOMLDecodeError) as exc:
        raise CheckpointError(f"{path}: incomplete or corrupt checkpoint ({type(exc).__name__}: {exc})") from None
    sim = cls(cfg, capacity=capacity)
    restore(sim, arrays, path)
    for key in PYTHON_STATE:
        setattr(sim.stepper, key, python_state[key])
    if saved_structure.get("kernel_mode") != sim.kernel_structure["kernel_mode"]:
        sim.grid.rebuild_requested[None] = 1  # the other mode keeps other neighbour lists
    return sim


def restore(sim, arrays: dict[str, np.ndarray], path: Path) -> None:
    """Copy the saved arrays into the fields of `sim`; the set of fields and their shapes must
    be this engine's."""
    pack = _pack(sim)
    shapes = pack.shapes()
    saved = {k for k in arrays if "." in k and not k.startswith(EXTRA)}
    if saved != set(shapes):
        missing, unknown = sorted(set(shapes) - saved), sorted(saved - set(shapes))
        raise CheckpointError(f"{path}: written by another version of the engine (missing fields "
                              f"{missing or 'none'}, unknown fields {unknown or 'none'})")
    for name, shape in shapes.items():
        if tuple(arrays[name].shape) != shape:
            raise CheckpointError(f"{path}: field {name} has shape {arrays[name].shape}, this engine's is {shape}")
    pack.write(arrays)
    sim.discs.count = int(sim.discs.n[None])  # the host's counts of the restored discs and walls
    sim.walls.count = int(sim.walls.n[None])
