"""What the Simulation refuses from a script, each with one error naming the argument: masses
that make dt unstable (the configuration's own time-step check, applied to the discs given),
step counts that are not whole numbers, a wall removed before now or across a periodic seam;
and advance_time."""

import math

import pytest

from conftest import config

DT = 1e-5


def test_discs_too_light_for_dt_are_refused_like_the_configuration(make_sim):
    sim = make_sim(config())
    # 1e-7 kg on k_n = 1e5 N/m: a collision lasts 2.2e-6 s, a fifth of dt (the paper run's
    # check asks for 20 steps a collision); without the check these reach 500 m/s
    with pytest.raises(ValueError, match=r"^masses: .*only 0\.2 steps per collision"):
        sim.add_discs([[0, 0.0099], [0.0199, 0.0099]], [0.01, 0.01], masses=[1e-7, 1e-7])
    assert sim.n_discs == 0  # nothing was added
    sim.add_discs([[0, 0.0099], [0.0199, 0.0099]], [0.01, 0.01], masses=[0.05, 0.05])  # the paper's mass
    assert sim.n_discs == 2


def test_radii_whose_rule_mass_is_too_light_are_refused_naming_radii(make_sim):
    sim = make_sim(config(deposition={"density": 100.0}))  # a disc of 0.1 mm radius: 3e-6 kg
    with pytest.raises(ValueError, match=r"^radii: .*steps per collision"):
        sim.add_disc((0.0, 0.5), 1e-4)


@pytest.mark.parametrize("steps", [2.7, math.nan, math.inf, -1, True, "3"])
def test_advance_refuses_a_step_count_that_is_not_a_whole_number(make_sim, steps):
    sim = make_sim(config())
    sim.add_disc((0.0, 0.5), 0.01)
    with pytest.raises(ValueError, match=r"^steps: must be a whole number"):
        sim.advance(steps)
    assert sim.step_count == 0


def test_advance_time_runs_the_steps_that_cover_the_time(make_sim):
    sim = make_sim(config())
    sim.add_disc((0.0, 0.5), 0.01)
    assert sim.advance_time(0.0123) == 1230 and sim.step_count == 1230  # a whole number of dt
    assert sim.advance_time(2.5 * DT) == 3 and sim.step_count == 1233  # rounded up: it covers the time
    sim.advance(3.0)  # an integral float is a whole number of steps
    assert sim.step_count == 1236
    assert sim.time == pytest.approx(1236 * DT)
    with pytest.raises(ValueError, match=r"^seconds: "):
        sim.advance_time(-1.0)


def test_a_wall_removed_before_now_is_refused(make_sim):
    sim = make_sim(config())
    with pytest.raises(ValueError, match=r"^wall\.remove_at: must be later than now"):
        sim.add_wall((0.0, 0.0), (1.0, 0.0), remove_at=-1.0)
    assert sim.n_walls == 0


def test_a_wall_across_the_periodic_seam_is_refused_from_a_script_as_from_a_configuration(make_sim):
    """Walls have no periodic image: Simulation.add_wall refuses one that reaches outside
    [r, L - r], as the configuration refuses its own walls (config/rules.py)."""
    sim = make_sim(config(domain={"periodic_x": 1.0}, deposition={"drop_point": [0.5, 0.6]}))
    with pytest.raises(ValueError, match=r"^wall: reaches x from -0.5 to 0.5 m; with domain.periodic_x = 1"):
        sim.add_wall([-0.5, 0.2], [0.5, 0.2])
    with pytest.raises(ValueError, match=r"^wall: reaches x from 0.8 to 1.2 m"):  # turning about (1, 0.2)
        sim.add_wall([0.8, 0.2], [0.95, 0.2], centre=(1.0, 0.2), omega=1.0)
    assert sim.add_wall([0.2, 0.2], [0.8, 0.2]) == 0 and sim.n_walls == 1
