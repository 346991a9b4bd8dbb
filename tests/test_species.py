"""Disc species (config/species.py, docs/laws.md "Species"): the mixing rules and the pair table
with hand-worked numbers, a collision of two species at the restitution of their pair on both
kernels, one species with the numbers of a world without species, species kept by snapshots,
checkpoints, exports (LAMMPS reads the types back), start_from and the renderer."""

import math
import subprocess

import numpy as np
import pytest

import taichi_pile as tp
from taichi_pile.config import ConfigError, Material
from taichi_pile.config.deposition import release_plan, species_plan
from taichi_pile.config.species import mixed_material
from taichi_pile import laws

from conftest import config

R = 0.0125
ZERO_G = (0.0, 0.0)


def two_species(a=None, b=None, pairs=(), **changes):
    """Species "a" and "b" of cfg.material with the keys given, half of the discs each."""
    species = [{"name": "a", "material": a or {}}, {"name": "b", "material": b or {}}]
    deposition = {"species": {"a": 0.5, "b": 0.5}, **changes.pop("deposition", {})}
    return config(species=species, pairs=list(pairs), deposition=deposition, **changes)


# ---- the mixing rules and the pair table -----------------------------------------------------

def test_mixing_rules_by_hand():
    """k 1e5 and 4e5 in series: 2 * 1e5 * 4e5 / 5e5 = 1.6e5; mu_s 0.8 and 0.2: sqrt(0.16) =
    0.4; mu_d 0.6 and 0.1: sqrt(0.06) = 0.24495; e 0.5 and 0.8: sqrt(0.4) = 0.63246."""
    cfg = two_species(a={"k_n": 1e5, "k_t": 1e5, "mu_s": 0.8, "mu_d": 0.6, "restitution": 0.5},
                      b={"k_n": 4e5, "k_t": 4e5, "mu_s": 0.2, "mu_d": 0.1, "restitution": 0.8})
    ab = cfg.pair_material(0, 1)
    assert ab.k_n == pytest.approx(1.6e5, rel=1e-12) and ab.k_t == pytest.approx(1.6e5, rel=1e-12)
    assert ab.mu_s == pytest.approx(0.4, rel=1e-12)
    assert ab.mu_d == pytest.approx(0.244949, rel=1e-5)
    assert ab.restitution == pytest.approx(0.632456, rel=1e-5)
    assert cfg.pair_material(1, 0) == ab
    assert cfg.pair_material(0, 0).mu_s == 0.8 and cfg.pair_material(1, 1).k_n == 4e5


def test_a_pairs_table_overrides_the_mixing_rule():
    """[[pairs]] a-b sets mu_s = mu_d = 0.1; its other keys stay mixed (k_n 1.6e5)."""
    cfg = two_species(a={"k_n": 1e5, "mu_s": 0.8, "mu_d": 0.6}, b={"k_n": 4e5, "mu_s": 0.2, "mu_d": 0.1},
                      pairs=[{"species": ["b", "a"], "material": {"mu_s": 0.1, "mu_d": 0.1}}])
    ab = cfg.pair_material(0, 1)
    assert (ab.mu_s, ab.mu_d) == (0.1, 0.1)
    assert ab.k_n == pytest.approx(1.6e5, rel=1e-12)
    assert cfg.pair_material(0, 0).mu_s == 0.8  # the species' own contacts unchanged


def test_a_pairs_table_decides_a_choice_the_species_differ_in():
    """Species of two tangential laws have no mixed law; a [[pairs]] table naming it decides."""
    a, b = {"tangential": "coulomb-spring"}, {"tangential": "stick-slip"}
    cfg = two_species(a=a, b=b, pairs=[{"species": ["a", "b"], "material": {"tangential": "stick-slip"}}])
    assert cfg.pair_material(0, 1).tangential == "stick-slip"
    assert cfg.pair_material(0, 0).tangential == "coulomb-spring"
    with pytest.raises(ConfigError, match=r"^species a and b.material.tangential: "):
        two_species(a=a, b=b)


def test_hertz_mixing_gives_the_series_modulus():
    """E = 1e7 and 4e7 Pa, nu = 0.3: E* = 1 / (0.91 / 1e7 + 0.91 / 4e7) = 8.7912e6 Pa, and
    with equal ratios G* is the series rule's too: 1 / (2 (2 - nu)(1 + nu) (1/E_a + 1/E_b))."""
    base = Material(normal="hertz", youngs_modulus=1e7, poisson_ratio=0.3)
    other = Material(normal="hertz", youngs_modulus=4e7, poisson_ratio=0.3)
    mix = mixed_material(base, other, "species")
    e_star = 1.0 / (0.91 / 1e7 + 0.91 / 4e7)
    assert laws.hertz_modulus(mix.youngs_modulus, mix.poisson_ratio) == pytest.approx(e_star, rel=1e-12)
    assert e_star == pytest.approx(8.7912e6, rel=1e-4)
    g_star = 1.0 / (2 * 1.7 * 1.3 * (1 / 1e7 + 1 / 4e7))
    assert laws.mindlin_modulus(mix.youngs_modulus, mix.poisson_ratio) == pytest.approx(g_star, rel=1e-12)


@pytest.mark.parametrize("changes, key", [
    (dict(species=[{"name": "a"}, {"name": "b"}]), "deposition.species"),
    (dict(species=[{"name": "a"}, {"name": "a"}], deposition={"species": ["a"]}), "species[1].name"),
    (dict(species=[{"name": "a"}], deposition={"species": {"c": 1.0}}), "deposition.species.c"),
    (dict(species=[{"name": "a"}, {"name": "b"}], deposition={"species": {"a": 0.5, "b": 0.4}}),
     "deposition.species"),
    (dict(species=[{"name": "a"}, {"name": "b"}], deposition={"species": ["a", "x"]}), "deposition.species[1]"),
    (dict(species=[{"name": "a"}], pairs=[{"species": ["a", "z"]}]), "pairs[0].species"),
    (dict(pairs=[{"species": ["a", "a"]}]), "pairs"),
    (dict(species=[{"name": "1a"}]), "species[0].name"),
    (dict(species=[{"name": "a", "colour": "red-ish"}]), "species[0].colour"),
    (dict(species=[{"name": "a", "material": {"mu_s": 0.1, "mu_d": 0.3}}]), "species[0].material.mu_d"),
    (dict(species=[{"name": "a", "material": {"tangential": "coulomb-spring"}}, {"name": "b"}],
          deposition={"species": ["a", "b"]}), "species a and b.material.tangential"),
    (dict(species=[{"name": f"s{k}"} for k in range(9)], deposition={"species": ["s0"]}), "species"),
])
def test_bad_species_input_names_its_key(changes, key):
    with pytest.raises(ConfigError) as exc:
        config(**changes)
    assert str(exc.value).startswith(key + ":"), str(exc.value)


def test_deposition_species_by_fraction_and_by_list():
    cfg = two_species(deposition={"n_discs": 4000, "species": {"a": 0.25, "b": 0.75}})
    s = species_plan(cfg)
    assert np.mean(s == 0) == pytest.approx(0.25, abs=0.03)  # 4,000 draws: sigma 0.007
    assert np.array_equal(s, species_plan(cfg))  # seeded
    listed = species_plan(two_species(deposition={"n_discs": 7, "species": ["b", "b", "a"]}))
    assert listed.tolist() == [1, 1, 0, 1, 1, 0, 1]


def test_each_species_draws_its_own_sizes_and_masses():
    cfg = config(species=[{"name": "big", "diameters": {"distribution": "mono", "value": 0.04}, "mass": 0.2},
                          {"name": "small", "diameters": {"distribution": "uniform", "min": 0.01, "max": 0.02},
                           "density": 100.0}],
                 deposition={"n_discs": 200, "species": {"big": 0.5, "small": 0.5}})
    d, _ = release_plan(cfg)
    s = species_plan(cfg)
    assert np.all(d[s == 0] == 0.04) and np.all((d[s == 1] >= 0.01) & (d[s == 1] <= 0.02))
    assert cfg.disc_mass(0.02, 0) == 0.2
    assert cfg.disc_mass(0.01, 1) == pytest.approx(100.0 * math.pi * 1e-4, rel=1e-12)


# ---- the pair's law in the kernels ---------------------------------------------------------------

@pytest.fixture(params=["serial", "parallel"])
def kernel_mode(request):
    return request.param


def _rebound(sim, ids_velocities):
    """Step until the one contact opens; the relative normal velocity after over before."""
    started = False
    for _ in range(4000):
        sim.advance(1)
        live = len(sim.snapshot().contacts)
        started = started or live > 0
        if started and not live:
            break
    assert started, "no contact"
    v = sim.snapshot().velocity
    return (v[1, 0] - v[0, 0]) / ids_velocities


@pytest.mark.parametrize("pair, expected", [((0, 0), 0.5), ((1, 1), 0.8), ((0, 1), math.sqrt(0.4))])
def test_two_species_collide_at_the_restitution_of_their_pair(make_sim, kernel_mode, pair, expected):
    """Species a (e = 0.5) and b (e = 0.8): a-a rebounds at 0.5, b-b at 0.8, a-b at the mixed
    sqrt(0.4) = 0.632 (MODEL.md's |de| <= 0.01)."""
    cfg = two_species(a={"restitution": 0.5}, b={"restitution": 0.8}, gravity=ZERO_G,
                      numerics={"kernel_mode": kernel_mode})
    sim = make_sim(cfg)
    sim.add_discs([(-R - 1e-4, 1.0), (R + 1e-4, 1.0)], [R, R], velocities=[(0.5, 0.0), (-0.5, 0.0)],
                  species=np.array(pair))
    assert _rebound(sim, 1.0) == pytest.approx(expected, abs=0.01)


def test_a_pairs_table_sets_the_collision(make_sim):
    cfg = two_species(a={"restitution": 0.5}, b={"restitution": 0.8}, gravity=ZERO_G,
                      pairs=[{"species": ["a", "b"], "material": {"restitution": 0.3}}])
    sim = make_sim(cfg)
    sim.add_discs([(-R - 1e-4, 1.0), (R + 1e-4, 1.0)], [R, R], velocities=[(0.5, 0.0), (-0.5, 0.0)],
                  species=np.array([1, 0]))
    assert _rebound(sim, 1.0) == pytest.approx(0.3, abs=0.01)


def test_species_index_is_checked(make_sim):
    sim = make_sim(two_species())
    with pytest.raises(ValueError, match=r"species\[0\]: must be a species index in \[0, 2\)"):
        sim.add_discs([(0.0, 1.0)], [R], species=np.array([2]))


# ---- one species: the numbers of a world without species ------------------------------------------

def _small_run(cfg, out):
    cfg = cfg.replace(deposition={"n_discs": 40, "drop_point": [0.0, 0.5], "interval": 0.05, "jitter": 0.01,
                                  "diameters": {"distribution": "mono", "value": 0.03}},
                      output={"snapshot_every": 0.5, "movie": False})
    return tp.deposit(cfg, out=out, progress=False)


def test_one_species_written_out_gives_the_same_run(tmp_path):
    """The defaults as one [[species]] table: the same final state, bit for bit, and the same
    frame file (no species array in it)."""
    plain = _small_run(config(), tmp_path / "plain")
    named = _small_run(config(species=[{"name": "grains"}]), tmp_path / "named")
    a, b = plain.final, named.final
    for name in ("position", "velocity", "radius", "mass", "angle", "omega"):
        assert np.array_equal(getattr(a, name), getattr(b, name)), name
    assert np.array_equal(a.contacts.normal_force, b.contacts.normal_force)
    assert "species" not in np.load(named.path / "final.npz").files


def test_two_species_of_one_material_step_as_one(tmp_path):
    """Two species that are both cfg.material (pair table compiled in, every pair looked up)
    give the run of one species bit for bit: the table holds the same numbers."""
    plain = _small_run(config(), tmp_path / "plain")
    mixed = _small_run(config(species=[{"name": "a"}, {"name": "b"}], deposition={"species": ["a", "b"]}),
                       tmp_path / "mixed")
    assert np.array_equal(plain.final.position, mixed.final.position)
    assert mixed.final.species.tolist()[:4] == [0, 1, 0, 1]


# ---- species kept on disk --------------------------------------------------------------------------

@pytest.fixture(scope="module")
def mixed_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("species") / "mix"
    cfg = config(species=[{"name": "rough", "material": {"mu_s": 0.8, "mu_d": 0.6}, "colour": "#ff0000"},
                          {"name": "smooth", "material": {"mu_s": 0.2, "mu_d": 0.1}, "colour": "#0000ff"}],
                 deposition={"n_discs": 30, "drop_point": [0.0, 0.4], "interval": 0.05, "jitter": 0.01,
                             "diameters": {"min": 0.02, "max": 0.03}, "species": ["rough", "smooth", "smooth"]},
                 output={"snapshot_every": 0.25, "movie": False})
    return tp.deposit(cfg, out=out, progress=False)


def test_species_survive_snapshots_checkpoints_and_from_run(mixed_run, tmp_path):
    final = mixed_run.final
    assert final.species.tolist() == ([0, 1, 1] * 10)
    sim = tp.Simulation.from_run(mixed_run)
    assert sim.snapshot().species.tolist() == final.species.tolist()
    path = sim.save(tmp_path / "mix.npz")
    back = tp.Simulation.load(path)
    assert back.snapshot().species.tolist() == final.species.tolist()
    sim.advance(200)
    back.advance(200)
    assert np.array_equal(sim.snapshot().position, back.snapshot().position)


def test_start_from_keeps_the_old_species(mixed_run, tmp_path):
    cfg = mixed_run.config.replace(deposition={"n_discs": 5, "species": ["smooth"]})
    run = tp.deposit(cfg, out=tmp_path / "more", start_from=mixed_run.path, progress=False)
    assert run.final.species.tolist() == [0, 1, 1] * 10 + [1] * 5
    lacking = config(deposition={"n_discs": 5})
    with pytest.raises(tp.RunError, match="species 'rough'"):
        tp.deposit(lacking, out=tmp_path / "lacking", start_from=mixed_run.path, progress=False)
    changed = mixed_run.config.replace(species=[{"name": "rough"}, {"name": "smooth"}])
    with pytest.raises(tp.RunError, match="species 'rough' has another material"):
        tp.deposit(changed, out=tmp_path / "changed", start_from=mixed_run.path, progress=False)


def test_colour_by_species_paints_each_species_its_colour(mixed_run):
    from taichi_pile.viz.camera import View
    from taichi_pile.viz.colours import disc_colours

    view = View.for_snapshots(mixed_run.final, config=mixed_run.config)
    fills = disc_colours(mixed_run.final, "species", view)
    assert fills[0].tolist() == [255.0, 0.0, 0.0] and fills[1].tolist() == [0.0, 0.0, 255.0]
    image = tp.render(mixed_run, colour_by="species")  # a run: its configuration's colours
    assert np.all(image == [255, 0, 0], axis=2).sum() > 100
    assert np.all(image == [0, 0, 255], axis=2).sum() > 100


def test_exports_carry_the_species(mixed_run, tmp_path):
    data = tp.export(mixed_run, tmp_path / "mix.data", format="lammps-data")
    text = data.read_text()
    assert "2 atom types" in text
    atoms = text.split("Atoms # sphere\n\n")[1].split("\n\n")[0].splitlines()
    assert [int(line.split()[1]) for line in atoms[:3]] == [1, 2, 2]
    import meshio

    pvd = tp.export(mixed_run, tmp_path / "vtk" / "mix.pvd", format="vtk", frames="final")
    vtu = sorted((tmp_path / "vtk").glob("*.vtu"))[-1]
    assert meshio.read(vtu).point_data["species"][:30].tolist() == [0, 1, 1] * 10
    assert pvd.exists()


def test_lammps_reads_the_species_as_types(mixed_run, tmp_path):
    data = tp.export(mixed_run, tmp_path / "mix.data", format="lammps-data")
    script = tmp_path / "in.read"
    script.write_text(f"units si\ndimension 2\natom_style sphere\nboundary f f p\nread_data {data}\n"
                      "group one type 1\ngroup two type 2\n")
    out = subprocess.run(["lmp", "-in", str(script), "-log", "none"], capture_output=True, text=True,
                         cwd=tmp_path, timeout=60)
    assert out.returncode == 0, out.stdout + out.stderr
    assert "10 atoms in group one" in out.stdout and "20 atoms in group two" in out.stdout
