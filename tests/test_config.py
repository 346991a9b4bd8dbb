"""Configuration: defaults, TOML round trip, nested updates, validation, derived values."""

import pytest

import taichi_pile as tp
from taichi_pile.config import warn_worst_case
from taichi_pile.laws import (damping_ratio, rebound_clipped, rebound_unclipped, tangential_damping,
                              time_step_report)


def test_defaults_are_the_papers_run():
    c = tp.Config()
    d = c.deposition
    assert (d.n_discs, d.mass, d.drop_point, d.interval) == (600, 0.05, (0.0, 3.0), 0.1)
    assert (d.diameters.distribution, d.diameters.min, d.diameters.max) == ("uniform", 0.015, 0.05)
    m = c.material
    assert (m.k_n, m.k_t, m.eps, m.restitution, m.mu_s, m.mu_d) == (1e5, 1e5, 1e-2, 0.5, 0.5, 0.4)
    assert c.dt == 1e-5 and c.rotation is False and c.gravity == (0.0, -9.81)
    assert c.floor_material == c.material  # the medium has the discs' properties
    assert tangential_damping(m, 0.05) == pytest.approx(141.42, abs=0.01)
    assert tangential_damping(m, 0.03) == pytest.approx(109.54, abs=0.01)  # 2 sqrt(0.03 * 1e5)


def test_toml_round_trip(tmp_path):
    c = tp.Config().replace(material={"mu_s": 0.8}, floor={"mu_d": 0.2}, rotation=True,
                            deposition={"diameters": {"distribution": "mono", "value": 0.03}})
    path = tmp_path / "c.toml"
    c.to_toml(path)
    assert tp.Config.from_toml(path) == c
    assert tp.Config.from_toml(path).floor_material.mu_d == 0.2


def test_replace_and_dotted_updates():
    c = tp.Config().replace(material={"mu_s": 0.8})
    assert c.material.mu_s == 0.8 and c.material.mu_d == 0.4  # partial: the rest kept
    d = tp.Config().with_values({"material.mu_s": 0.8, "deposition.diameters.max": 0.04})
    assert d.material == c.material and d.deposition.diameters.max == 0.04


@pytest.mark.parametrize("change, key", [
    (dict(material={"k_n": -1.0}), "material.k_n"),
    (dict(material={"k_t": 0}), "material.k_t"),
    (dict(material={"mu_d": 0.9}), "material.mu_d"),
    (dict(material={"restitution": 0.0}), "material.restitution"),
    (dict(material={"restitution": 1.2}), "material.restitution"),
    (dict(floor={"mu_d": 0.7}), "floor.mu_d"),
    (dict(material={"bogus": 1}), "material.bogus"),
    (dict(dt=0.0), "dt"),
    (dict(dt=1e-3), "dt"),
    (dict(deposition={"n_discs": 0}), "deposition.n_discs"),
    (dict(deposition={"diameters": {"min": 0.06}}), "deposition.diameters.min"),
    (dict(deposition={"release": "sometimes"}), "deposition.release"),
    (dict(output={"colour_by": "mood"}), "output.colour_by"),
])
def test_bad_values_name_the_key(change, key):
    with pytest.raises(tp.ConfigError) as err:
        tp.Config().replace(**change)
    assert str(err.value).startswith(key)


def test_unknown_top_level_key_and_bad_toml(tmp_path):
    with pytest.raises(tp.ConfigError, match="^nonsense: unknown key"):
        tp.Config.from_dict({"nonsense": 1})
    bad = tmp_path / "bad.toml"
    bad.write_text("[material\nk_n = 1")
    with pytest.raises(tp.ConfigError, match="bad.toml: not valid TOML"):
        tp.Config.from_toml(bad)
    with pytest.raises(tp.ConfigError, match="missing.toml: no such"):
        tp.Config.from_toml(tmp_path / "missing.toml")


def test_refused_time_step_names_dt_collision_time_and_the_largest_allowed():
    with pytest.raises(tp.ConfigError) as err:
        tp.Config().replace(dt=2e-4)
    msg = str(err.value)
    assert "dt = 0.0002" in msg and "1.5708e-03 s" in msg and "largest dt allowed is 7.854e-05" in msg


def test_worst_case_of_the_size_distribution_warns():
    # the paper's own worst case is known safe (silent: tests/test_api_path.py); a larger dt is not
    with pytest.warns(tp.StabilityWarning, match="13 of the smallest"):
        warn_worst_case(tp.Config().replace(dt=1.1e-5))
    rep = time_step_report(tp.Config())
    assert rep.collision_time == pytest.approx(1.5708e-3, rel=1e-4)
    assert rep.worst_contacts == 13 and rep.c_worst > 0.30 > rep.c_single


# the classical damping ratio of e, worked by hand: -ln e / sqrt(pi^2 + ln^2 e), e.g. for
# e = 0.5: 0.693147 / sqrt(9.869604 + 0.480453) = 0.215453; and MODEL.md section 3's rebound
# of that ratio when the normal force is clipped
@pytest.mark.parametrize("e, zeta, clipped_rebound_of_classical",
                         [(0.5, 0.215453, 0.5503), (0.9, 0.033519, 0.9020), (0.3, 0.357857, 0.3971)])
def test_restitution_to_damping_ratio(e, zeta, clipped_rebound_of_classical):
    classical = damping_ratio(e, clipped=False)
    assert classical == pytest.approx(zeta, abs=2e-6)
    assert rebound_unclipped(classical) == pytest.approx(e, abs=1e-12)
    assert rebound_clipped(classical) == pytest.approx(clipped_rebound_of_classical, abs=1e-4)
    assert rebound_clipped(damping_ratio(e, clipped=True)) == pytest.approx(e, abs=1e-10)
