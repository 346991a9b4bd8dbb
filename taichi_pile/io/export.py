"""Export a run directory to the formats of other tools: OVITO, ParaView, LAMMPS.

Reads run directories only (no engine, no Taichi). Every file is written atomically.

Formats (`format=`):

    "xyz"          extended XYZ, one file for the whole series (OVITO, ASE). Each frame is
                   a count line, a comment line
                       Properties=id:I:1:pos:R:3:radius:R:1:velo:R:3:order:I:1:contacts:I:1
                       Time=<s> Timestep=<step> pbc="F F F"
                   and one line a disc.
    "vtk"          a VTU file a frame (written with meshio) and a PVD index of them (ParaView's
                   time series): `path` names the .pvd, the frames are <stem>_NNNNNN.vtu next to
                   it. Points 0..N-1 are the discs (point data id, radius, velocity, order,
                   species, contacts); points N.. are the feet of the floor and wall contacts ((x, 0, 0)
                   on the floor, the closest point of the segment on a wall), with id = 0 and
                   radius 0. The contact network is one line cell a contact with
                   cell data normal_force, tangential_force, overlap and static (1 = sticking).
                   Draw the discs with "Point Gaussian" or a Glyph scaled by radius.
    "lammps-dump"  a LAMMPS text dump, all frames in one file (as `dump custom` with
                   `dump_modify time yes` writes it):
                       ITEM: ATOMS id type x y z radius vx vy vz omegaz mass order contacts
    "lammps-data"  one state as a `read_data` file for `atom_style sphere` (exactly one frame:
                   frames="final" by default). See write_lammps_data for the mass mapping.

Conventions common to all formats: SI units; id = disc index + 1 (LAMMPS wants ids from 1;
the same ids everywhere so that files of different formats can be matched); z = 0 for every
disc; order is the drop order (0 first); contacts is the number of live contacts of the disc,
floor contacts included; a disc's species (its index in the run's [[species]]) is the
"species" point data in VTK and the atom type (species + 1) in the LAMMPS files. Frames ("all", "final", or "T0:T1" for the frames with
T0 <= time <= T1, either end may be left out) come as stored: display frames in float32
(written here with 17 significant digits, so they read back exactly), the final state in float64.
"""

from __future__ import annotations

import math
import os
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import Callable, Iterable

import numpy as np

from ..progress import ProgressBar
from .atomic import WRITE_ERRNOS, publish, temporary_next_to, write_atomic, write_failure, write_text_atomic
from .rundir import Run, load_run
from .snapshot import RunError, Snapshot

FORMATS = ("xyz", "vtk", "lammps-dump", "lammps-data")
EXTENSIONS = {"xyz": ".xyz", "vtk": ".pvd", "lammps-dump": ".dump", "lammps-data": ".data"}

XYZ_PROPERTIES = "id:I:1:pos:R:3:radius:R:1:velo:R:3:order:I:1:contacts:I:1"
DUMP_COLUMNS = "id type x y z radius vx vy vz omegaz mass order contacts"


def export(run: Run | str | Path, path: str | Path, format: str, frames: str | None = None,
           progress: bool = False) -> Path:
    """Write the frames of `run` (a Run or a run directory) to `path` in `format`; return the
    file written (for "vtk" the .pvd index). frames: "all" (the default), "final" (the default
    for "lammps-data"), or "T0:T1". A missing or incomplete run raises RunError; a bad format or
    frame selection raises ValueError naming it."""
    if format not in FORMATS:
        raise RunError(f"format: must be one of {', '.join(FORMATS)}; got {format!r}")
    run = run if isinstance(run, Run) else load_run(run)
    frames = frames or ("final" if format == "lammps-data" else "all")
    snaps = select_frames(run, frames)
    path = Path(path)
    if format == "lammps-data":
        if len(snaps) != 1:
            raise RunError(f"frames: lammps-data holds one state; {frames!r} selects {len(snaps)} frames "
                             f"(use 'final' or a range holding one frame)")
        write_lammps_data(snaps[0], path, title=f"taichi-pile run {run.path.name}")
        return path
    bar = ProgressBar(len(snaps), label=f"export {format}", enabled=progress)
    counted = _counting(snaps, bar)
    if format == "xyz":
        write_atomic(path, lambda fh: _write_xyz(fh, counted), binary=False)
    elif format == "lammps-dump":
        write_atomic(path, lambda fh: _write_dump(fh, counted), binary=False)
    else:
        write_vtk_series(counted, path)
    bar.close(f"{len(snaps)} frames -> {path}")
    return path


def select_frames(run: Run, frames: str) -> list[Snapshot]:
    """The snapshots `frames` names: "all", "final", or "T0:T1" (inclusive, seconds)."""
    if frames == "final":
        return [run.final]
    if frames == "all":
        return list(run.snapshots)
    lo, sep, hi = frames.partition(":")
    try:
        if not sep:
            raise ValueError
        t0 = float(lo) if lo.strip() else -math.inf
        t1 = float(hi) if hi.strip() else math.inf
    except ValueError:
        raise RunError(f"frames: must be 'all', 'final' or 'T0:T1' (seconds), got {frames!r}") from None
    times = run.snapshots.times
    chosen = np.flatnonzero((times >= t0) & (times <= t1))
    if len(chosen) == 0:  # a RunError, a ValueError: the CLI says it in one line
        span = f"its frames span {times.min():g} to {times.max():g} s" if len(times) else "it has no frames"
        raise RunError(f"frames: no frame of {run.path} lies in {frames!r} ({span})")
    return [run.snapshots[int(k)] for k in chosen]


def _counting(snaps: list[Snapshot], bar: ProgressBar) -> Iterable[Snapshot]:
    for k, snap in enumerate(snaps):
        yield snap
        bar.update(k + 1)


def contacts_per_disc(snap: Snapshot) -> np.ndarray:
    """The number of live contacts of each disc, the floor's included."""
    c = snap.contacts
    j = c.j[c.j >= 0]
    return (np.bincount(c.i, minlength=snap.n_discs) + np.bincount(j, minlength=snap.n_discs)).astype(np.int64)


def _g(x) -> str:
    """A number with the 17 significant digits that read back to the same float64."""
    return f"{float(x):.17g}"


def _num(a) -> np.ndarray:
    return np.asarray(a, dtype=np.float64)


# ---- extended XYZ ------------------------------------------------------------------------------


def _write_xyz(fh, snaps: Iterable[Snapshot]) -> None:
    for snap in snaps:
        n = snap.n_discs
        fh.write(f"{n}\nProperties={XYZ_PROPERTIES} Time={_g(snap.time)} Timestep={snap.step} pbc=\"F F F\"\n")
        pos, vel = _num(snap.position), _num(snap.velocity)
        table = np.column_stack([np.arange(1, n + 1), pos, np.zeros(n), _num(snap.radius), vel,
                                 np.zeros(n), snap.order, contacts_per_disc(snap)])
        np.savetxt(fh, table, fmt=["%d"] + ["%.17g"] * 7 + ["%d", "%d"])


# ---- LAMMPS ------------------------------------------------------------------------------------


def _box(snap: Snapshot) -> tuple[tuple[float, float], tuple[float, float], tuple[float, float]]:
    """A box around the discs, a largest diameter of margin on each side; z thin around 0."""
    if snap.n_discs == 0:
        return (-1.0, 1.0), (-1.0, 1.0), (-0.5, 0.5)
    pos, r = _num(snap.position), _num(snap.radius)
    margin = 2.0 * r.max()
    lo = (pos - r[:, None]).min(axis=0) - margin
    hi = (pos + r[:, None]).max(axis=0) + margin
    return (lo[0], hi[0]), (lo[1], hi[1]), (-margin / 2, margin / 2)


def _write_dump(fh, snaps: Iterable[Snapshot]) -> None:
    for snap in snaps:
        n = snap.n_discs
        (xlo, xhi), (ylo, yhi), (zlo, zhi) = _box(snap)
        fh.write(f"ITEM: TIME\n{_g(snap.time)}\nITEM: TIMESTEP\n{snap.step}\nITEM: NUMBER OF ATOMS\n{n}\n"
                 f"ITEM: BOX BOUNDS ff ff pp\n{_g(xlo)} {_g(xhi)}\n{_g(ylo)} {_g(yhi)}\n{_g(zlo)} {_g(zhi)}\n"
                 f"ITEM: ATOMS {DUMP_COLUMNS}\n")
        pos, vel = _num(snap.position), _num(snap.velocity)
        table = np.column_stack([np.arange(1, n + 1), lammps_types(snap), pos, np.zeros(n), _num(snap.radius),
                                 vel, np.zeros(n), _num(snap.omega), _num(snap.mass), snap.order,
                                 contacts_per_disc(snap)])
        np.savetxt(fh, table, fmt=["%d", "%d"] + ["%.17g"] * 9 + ["%d", "%d"])


def lammps_types(snap: Snapshot) -> np.ndarray:
    """Each disc's LAMMPS atom type: its species + 1 (types count from 1; one species: 1)."""
    return np.asarray(snap.species, dtype=np.int64) + 1


def lammps_density(snap: Snapshot) -> np.ndarray:
    """The density column of a `read_data` file for atom_style sphere: LAMMPS sets each
    particle's mass to density * 4/3 pi r^3 (the sphere's volume, also with `dimension 2`), so
    density = m / (4/3 pi r^3) gives every disc in LAMMPS the mass it has here."""
    r = _num(snap.radius)
    return _num(snap.mass) / (4.0 / 3.0 * math.pi * r**3)


def write_lammps_data(snap: Snapshot, path: str | Path, title: str = "taichi-pile") -> None:
    """One state as a LAMMPS data file for `atom_style sphere` with `dimension 2` and
    `units si`: an atom type a species (lammps_types), the box of _box (z thin around 0, to be periodic in z), the
    Atoms section `id type diameter density x y z` and the Velocities section
    `id vx vy vz wx wy wz` (wz = the disc's angular velocity).

    Mass: our discs are 2D with mass m (given, or density_2D pi R^2). LAMMPS derives a sphere's
    mass from its density column as density * 4/3 pi r^3 (read_data does this in 2D too), so
    the column is m / (4/3 pi r^3) and LAMMPS's mass equals ours exactly. The moment of inertia
    then is LAMMPS's sphere value 2/5 m r^2, not the disc's 1/2 m r^2 used here: rotational
    dynamics continued in LAMMPS differ from ours by that factor.
    """
    n = snap.n_discs
    (xlo, xhi), (ylo, yhi), (zlo, zhi) = _box(snap)
    head = (f"LAMMPS data file: {title}, t = {_g(snap.time)} s, step {snap.step} "
            f"(atom_style sphere, dimension 2, units si)\n\n"
            f"{n} atoms\n{int(lammps_types(snap).max(initial=1))} atom types\n\n"
            f"{_g(xlo)} {_g(xhi)} xlo xhi\n{_g(ylo)} {_g(yhi)} ylo yhi\n{_g(zlo)} {_g(zhi)} zlo zhi\n\n")
    ids = np.arange(1, n + 1)
    pos, vel = _num(snap.position), _num(snap.velocity)
    atoms = np.column_stack([ids, lammps_types(snap), 2.0 * _num(snap.radius), lammps_density(snap), pos, np.zeros(n)])
    velocities = np.column_stack([ids, vel, np.zeros((n, 3)), _num(snap.omega)])

    def write(fh):
        fh.write(head)
        fh.write("Atoms # sphere\n\n")
        np.savetxt(fh, atoms, fmt=["%d", "%d"] + ["%.17g"] * 5)
        fh.write("\nVelocities\n\n")
        np.savetxt(fh, velocities, fmt=["%d"] + ["%.17g"] * 6)

    write_atomic(Path(path), write, binary=False)


# ---- VTK (meshio) and the PVD index --------------------------------------------------------------


def _feet(snap: Snapshot, pos: np.ndarray, rows: np.ndarray) -> np.ndarray:
    """Where the boundary contacts `rows` touch: (x_i, 0) on the floor, the closest point of
    the segment on wall w = -2 - j."""
    c = snap.contacts
    i = c.i[rows].astype(np.int64)
    feet = np.column_stack([pos[i, 0], np.zeros(len(rows))])
    on_wall = c.j[rows] <= -2
    if on_wall.any():
        seg = np.asarray(snap.walls, dtype=float)[-2 - c.j[rows][on_wall]]
        a, b, x = seg[:, :2], seg[:, 2:], pos[i[on_wall]]
        ab = b - a
        s = np.clip(np.sum((x - a) * ab, axis=1) / np.sum(ab * ab, axis=1), 0.0, 1.0)
        feet[on_wall] = a + s[:, None] * ab
    return feet


def vtk_mesh(snap: Snapshot):
    """One frame as a meshio.Mesh: the discs and the floor contacts' feet as points, the
    contacts as line cells (see the module docstring)."""
    import meshio

    n = snap.n_discs
    c = snap.contacts
    floor = np.flatnonzero(c.j < 0)  # the floor (j = -1) and the walls (j = -2 - w)
    pos = _num(snap.position)
    feet = _feet(snap, pos, floor)
    points = np.column_stack([np.vstack([pos, feet]), np.zeros(n + len(floor))])
    ends = np.asarray(c.j, dtype=np.int64).copy()
    ends[floor] = n + np.arange(len(floor))
    lines = np.column_stack([np.asarray(c.i, dtype=np.int64), ends])

    def padded(values, fill=0):
        values = np.asarray(values)
        return np.concatenate([values, np.full(len(floor), fill, dtype=values.dtype)])

    vel = np.column_stack([_num(snap.velocity), np.zeros(n)])
    point_data = {
        "id": padded(np.arange(1, n + 1, dtype=np.int64)),
        "radius": padded(_num(snap.radius)),
        "velocity": np.vstack([vel, np.zeros((len(floor), 3))]),
        "order": padded(np.asarray(snap.order, dtype=np.int64), -1),
        "species": padded(np.asarray(snap.species, dtype=np.int64), -1),
        "contacts": padded(contacts_per_disc(snap)),
    }
    cell_data = {
        "normal_force": [_num(c.normal_force)],
        "tangential_force": [_num(c.tangential_force)],
        "overlap": [_num(c.overlap)],
        "static": [np.asarray(c.static, dtype=np.int8)],
    }
    return meshio.Mesh(points, [("line", lines)], point_data=point_data, cell_data=cell_data)


def _write_with(path: Path, writer: Callable[[Path], None]) -> None:
    """Run a library writer that takes a file name onto a temporary file, then publish it."""
    tmp = temporary_next_to(path, RunError)
    try:
        writer(tmp)
        publish(tmp, path)
    except OSError as exc:
        if exc.errno in WRITE_ERRNOS:  # a full disk...: the file named, nothing partial left
            raise RunError(write_failure(path, exc)) from None
        raise
    finally:
        if tmp.exists():
            os.unlink(tmp)


def write_vtk_series(snaps: Iterable[Snapshot], path: str | Path) -> None:
    """A VTU file a frame, <stem>_NNNNNN.vtu, and the PVD index `path` listing them with their
    times (written last, so that it never names a missing frame)."""
    import meshio

    path = Path(path)
    collection = ET.Element("VTKFile", type="Collection", version="0.1")
    datasets = ET.SubElement(collection, "Collection")
    for k, snap in enumerate(snaps):
        name = f"{path.stem}_{k:06d}.vtu"
        mesh = vtk_mesh(snap)
        _write_with(path.parent / name, lambda tmp: meshio.write(tmp, mesh, file_format="vtu"))
        ET.SubElement(datasets, "DataSet", timestep=_g(snap.time), group="", part="0", file=name)
    ET.indent(collection)
    write_text_atomic(path, '<?xml version="1.0"?>\n' + ET.tostring(collection, encoding="unicode") + "\n")
