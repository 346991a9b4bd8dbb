"""tp.export and `taichi-pile export`, read back by the real clients: OVITO (extended XYZ and
the LAMMPS dump), VTK (the VTU frames of the PVD series) and LAMMPS itself (read_data of the
pile and 100 granular steps). The run is a small synthetic one written with RunWriter, so no
simulation is needed: three frames with 3, 4 and 5 discs, disc-disc and floor contacts."""

import re
import shutil
import subprocess
import xml.etree.ElementTree as ET

import numpy as np
import pytest
from ovito.io import import_file
from vtkmodules.util.numpy_support import vtk_to_numpy
from vtkmodules.vtkIOXML import vtkXMLUnstructuredGridReader

import taichi_pile as tp
from taichi_pile.cli import main
from taichi_pile.io.export import contacts_per_disc, lammps_density
from taichi_pile.io.rundir import RunWriter
from taichi_pile.io.snapshot import Contacts, Snapshot

R = 0.01
MASS = 0.05


def _frame(n: int, time: float, step: int) -> Snapshot:
    """n discs resting in a row on the floor, each touching the next and the floor."""
    x = np.arange(n) * (2 * R - 1e-4) + 0.1 * time
    position = np.column_stack([x, np.full(n, R - 1e-5)])
    velocity = np.column_stack([np.full(n, 0.01 * time), -0.02 * np.arange(n)])
    pairs_i = np.arange(n - 1)
    i = np.concatenate([pairs_i, np.arange(n)]).astype(np.int32)
    j = np.concatenate([pairs_i + 1, np.full(n, -1)]).astype(np.int32)
    m = len(i)
    contacts = Contacts(i=i, j=j, normal_force=np.linspace(0.1, 1.0, m), tangential_force=np.linspace(-0.05, 0.05, m),
                        overlap=np.full(m, 1e-5), static=np.arange(m) % 2 == 0, delta_t=np.zeros(m))
    return Snapshot(time=time, step=step, position=position, velocity=velocity, angle=np.zeros(n),
                    omega=np.linspace(0, 1, n), radius=R * (1 + 0.1 * np.arange(n)), mass=np.full(n, MASS),
                    order=np.arange(n, dtype=np.int32), force=np.zeros((n, 2)), contacts=contacts)


FRAMES = [(3, 0.0, 0), (4, 0.05, 5000), (5, 0.1, 10000)]


def same(read, stored) -> bool:
    """Values a client read equal the stored ones: exactly at the stored float32 precision
    (the display frames), within 2 ulp in float64 (OVITO's text parser is not always
    correctly rounded in the last bit)."""
    read, stored = np.asarray(read, dtype=float), np.asarray(stored)
    if stored.dtype == np.float32:
        return np.array_equal(read.astype(np.float32), stored)
    return np.allclose(read, stored, rtol=4.5e-16, atol=0)


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    path = tmp_path_factory.mktemp("export") / "synthetic"
    writer = RunWriter(path, manifest={"config": tp.Config().to_dict()})
    snaps = [_frame(*f) for f in FRAMES]
    for s in snaps:
        writer.add_frame(s)
    writer.finish(snaps[-1], {"n_discs": 5})
    return tp.load_run(path)


def test_xyz_series_reads_back_in_ovito(run, tmp_path):
    path = tp.export(run, tmp_path / "pile.xyz", format="xyz")
    pipeline = import_file(str(path))
    assert pipeline.source.num_frames == len(FRAMES)
    for k, snap in enumerate(run.snapshots):
        data = pipeline.compute(k)
        p = data.particles
        assert p.count == snap.n_discs
        assert np.array_equal(p.identifiers, np.arange(1, snap.n_discs + 1))
        assert same(p.positions[:, :2], snap.position)
        assert np.all(p.positions[:, 2] == 0)
        assert same(p["Radius"], snap.radius)
        assert same(p["Velocity"][:, :2], snap.velocity)
        assert np.array_equal(p["order"], snap.order)
        assert np.array_equal(p["contacts"], contacts_per_disc(snap))
        assert data.attributes["Time"] == pytest.approx(FRAMES[k][1])
        assert data.attributes["Timestep"] == FRAMES[k][2]


def test_contacts_per_disc_counts_both_ends_and_the_floor(run):
    # a row of 5: the end discs touch one neighbour and the floor, the inner ones two and the floor
    assert contacts_per_disc(run.final).tolist() == [2, 3, 3, 3, 2]


def test_lammps_dump_reads_back_in_ovito(run, tmp_path):
    path = tp.export(run, tmp_path / "pile.dump", format="lammps-dump", frames="0.04:")
    pipeline = import_file(str(path))
    assert pipeline.source.num_frames == 2  # the frames at 0.05 s and 0.1 s
    for k, snap in enumerate(run.snapshots[1:]):
        data = pipeline.compute(k)
        p = data.particles
        assert p.count == snap.n_discs
        assert np.array_equal(p.identifiers, np.arange(1, snap.n_discs + 1))
        assert same(p.positions[:, :2], snap.position)
        assert same(p["Radius"], snap.radius)
        assert same(p["Mass"], snap.mass)
        assert data.attributes["Timestep"] == snap.step
        assert data.attributes["Time"] == pytest.approx(snap.time)


def _read_vtu(path):
    reader = vtkXMLUnstructuredGridReader()
    reader.SetFileName(str(path))
    reader.Update()
    return reader.GetOutput()


def test_vtk_series_reads_back_in_vtk(run, tmp_path):
    pvd = tp.export(run, tmp_path / "vtk" / "pile.pvd", format="vtk")
    datasets = ET.parse(pvd).getroot().find("Collection").findall("DataSet")
    assert [float(d.get("timestep")) for d in datasets] == pytest.approx([f[1] for f in FRAMES])
    for d, snap in zip(datasets, run.snapshots):
        grid = _read_vtu(pvd.parent / d.get("file"))
        n, c = snap.n_discs, snap.contacts
        n_floor = int(np.sum(c.j < 0))
        assert grid.GetNumberOfPoints() == n + n_floor
        points = vtk_to_numpy(grid.GetPoints().GetData())
        assert np.array_equal(points[:n, :2], snap.position.astype(float))
        assert np.array_equal(points[n:, 1], np.zeros(n_floor))  # the floor contacts' feet
        pd, cd = grid.GetPointData(), grid.GetCellData()
        assert np.array_equal(vtk_to_numpy(pd.GetArray("radius"))[:n], snap.radius.astype(float))
        assert np.array_equal(vtk_to_numpy(pd.GetArray("id"))[:n], np.arange(1, n + 1))
        assert np.array_equal(vtk_to_numpy(pd.GetArray("contacts"))[:n], contacts_per_disc(snap))
        assert grid.GetNumberOfCells() == len(c)
        assert all(grid.GetCellType(k) == 3 for k in range(len(c)))  # VTK_LINE
        ends = np.array([[grid.GetCell(k).GetPointId(e) for e in (0, 1)] for k in range(len(c))])
        assert np.array_equal(ends[:, 0], c.i)
        disc_disc = c.j >= 0
        assert np.array_equal(ends[disc_disc, 1], c.j[disc_disc])
        assert np.all(ends[~disc_disc, 1] >= n)
        assert np.array_equal(vtk_to_numpy(cd.GetArray("normal_force")), c.normal_force.astype(float))
        assert np.array_equal(vtk_to_numpy(cd.GetArray("tangential_force")), c.tangential_force.astype(float))
        assert np.array_equal(vtk_to_numpy(cd.GetArray("static")), c.static.astype(np.int8))


LAMMPS_INPUT = """
units si
dimension 2
atom_style sphere
boundary f f p
comm_modify vel yes
read_data pile.data
pair_style gran/hooke/history 1.0e5 NULL 0.0 NULL 0.5 0
pair_coeff * *
neighbor 0.002 bin
fix integrate all nve/sphere
fix plane all enforce2d
fix down all gravity 9.81 vector 0 -1 0
fix floor all wall/gran hooke/history 1.0e5 NULL 0.0 NULL 0.5 0 yplane 0.0 NULL
variable total_mass equal mass(all)
thermo_style custom step atoms v_total_mass
thermo 50
timestep 1.0e-6
run 100
"""


def test_lammps_reads_the_data_file_and_runs_without_losing_a_disc(run, tmp_path):
    lmp = shutil.which("lmp") or shutil.which("lmp_serial")
    assert lmp, "LAMMPS is not installed (apt-get install lammps)"
    tp.export(run, tmp_path / "pile.data", format="lammps-data")
    (tmp_path / "in.pile").write_text(LAMMPS_INPUT)
    done = subprocess.run([lmp, "-in", "in.pile", "-log", "log.lammps"], cwd=tmp_path,
                          capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stdout[-2000:] + done.stderr[-2000:]
    log = (tmp_path / "log.lammps").read_text()
    rows = re.findall(r"^\s*(\d+)\s+(\d+)\s+([0-9.eE+-]+)\s*$", log, flags=re.M)
    final = run.final
    assert [int(r[0]) for r in rows] == [0, 50, 100]
    assert all(int(r[1]) == final.n_discs for r in rows)  # no disc lost
    assert float(rows[-1][2]) == pytest.approx(final.mass.sum(), rel=1e-12)  # LAMMPS's mass is ours
    assert lammps_density(final) == pytest.approx(MASS / (4 / 3 * np.pi * final.radius**3))


def test_frame_selection(run, tmp_path):
    assert tp.export(run, tmp_path / "f.xyz", format="xyz", frames="final") == tmp_path / "f.xyz"
    final = import_file(str(tmp_path / "f.xyz"))
    assert final.source.num_frames == 1
    assert run.final.position.dtype == np.float64  # the final state in full precision
    assert same(final.compute(0).particles.positions[:, :2], run.final.position)
    with pytest.raises(ValueError, match="frames"):
        tp.export(run, tmp_path / "g.xyz", format="xyz", frames="1:2")
    with pytest.raises(ValueError, match="lammps-data holds one state"):
        tp.export(run, tmp_path / "g.data", format="lammps-data", frames="all")
    with pytest.raises(ValueError, match="format"):
        tp.export(run, tmp_path / "g.x", format="pdb")
    assert not list(tmp_path.glob("g*"))


def test_cli_export_and_its_errors(run, tmp_path, capsys):
    assert main(["export", str(run.path), "--format", "lammps-dump", "--out", str(tmp_path / "a.dump")]) == 0
    assert import_file(str(tmp_path / "a.dump")).source.num_frames == len(FRAMES)
    capsys.readouterr()
    assert main(["export", str(tmp_path / "missing"), "--format", "xyz"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "missing" in err[0] and err[0].startswith("taichi-pile: error:")
    # an interrupted run (no final state, manifest not complete) is refused in one line too
    partial = tmp_path / "partial"
    RunWriter(partial, manifest={"config": tp.Config().to_dict()}).add_frame(_frame(2, 0.0, 0))
    assert main(["export", str(partial), "--format", "vtk", "--out", str(tmp_path / "p.pvd")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "incomplete" in err[0]
    assert not (tmp_path / "p.pvd").exists()


def test_vtk_feet_of_wall_contacts_lie_on_their_walls():
    """A disc touching a vertical wall and the floor: the wall contact's line ends at the
    closest point of the segment, the floor contact's at (x, 0)."""
    from taichi_pile.io.export import vtk_mesh

    contacts = Contacts(i=np.array([0, 0], np.int32), j=np.array([-1, -2], np.int32),
                        normal_force=np.ones(2), tangential_force=np.zeros(2), overlap=np.full(2, 1e-5),
                        static=np.ones(2, bool), delta_t=np.zeros(2))
    snap = Snapshot(time=0.0, position=np.array([[0.99, R]]), velocity=np.zeros((1, 2)), angle=np.zeros(1),
                    omega=np.zeros(1), radius=np.array([R]), mass=np.array([MASS]), order=np.zeros(1, np.int32),
                    force=np.zeros((1, 2)), contacts=contacts, walls=np.array([[1.0, 0.0, 1.0, 0.5]]),
                    wall_active=np.array([True]))
    mesh = vtk_mesh(snap)
    assert mesh.points[1, :2].tolist() == pytest.approx([0.99, 0.0], abs=1e-15)
    assert mesh.points[2, :2].tolist() == pytest.approx([1.0, R], abs=1e-15)
