"""Walls, the domain and containers in the configuration: TOML round trips, --set reaching
them, one error naming the key for bad geometry, the time-step check over wall materials, and
the shapes of taichi_pile/geometry.py measured (lengths, gaps, radii, angles to 1e-12)."""

import math
import re

import numpy as np
import pytest

import taichi_pile as tp
from taichi_pile import geometry
from taichi_pile.config import Container, Domain, Wall
from taichi_pile.laws import time_step_report

TOL = 1e-12
FLOOR_WALL = {"a": [-1.0, 0.5], "b": [1.0, 0.5]}

CONTAINERS = {
    "box": {"kind": "box", "width": 0.8, "height": 0.6, "lid": False, "material": {"mu_s": 0.7}},
    "box_lid": {"kind": "box", "width": 0.8, "height": 4.0, "lid": True, "x": 0.1},
    "silo": {"kind": "silo", "width": 0.6, "height": 1.5, "bottom": 0.5, "orifice": 0.12, "open_at": 2.5},
    "incline": {"kind": "incline", "angle": 25.0, "length": 1.5, "rough": True, "rough_diameter": 0.02},
    "drum": {"kind": "drum", "radius": 0.8, "segments": 48, "omega": 0.5, "centre": [0.2, 3.1],
             "material": {"k_n": 2e5, "mu_s": 0.6}},
}


def _cfg(**changes):
    return tp.Config().replace(**changes)


def _segment_ends(walls):
    return [(np.array(w.a), np.array(w.b)) for w in walls]


# ---- round trips -----------------------------------------------------------------------------


@pytest.mark.parametrize("name", list(CONTAINERS))
def test_toml_round_trip_with_walls_and_each_container(tmp_path, name):
    walls = [FLOOR_WALL | {"velocity": [0.1, 0.0], "material": {"mu_s": 0.2, "mu_d": 0.1}},
             {"a": [2.0, 0.0], "b": [2.0, 1.0], "centre": [2.0, 0.0], "omega": -0.3, "remove_at": 1.5}]
    c = _cfg(walls=walls, container=CONTAINERS[name], domain={"floor": name != "drum"})
    path = tmp_path / "c.toml"
    c.to_toml(path)
    back = tp.Config.from_toml(path)
    assert back == c
    assert back.walls[1].remove_at == 1.5 and back.walls[0].remove_at == math.inf
    assert back.all_walls == c.all_walls
    np.testing.assert_array_equal(back.glued_discs[0], c.glued_discs[0])
    assert "[[walls]]" in path.read_text() and "[container]" in path.read_text()


def test_walls_as_written_by_hand():
    text = """
[[walls]]
a = [-1.0, 0.0]
b = [-1.0, 2.0]

[[walls]]
a = [1.0, 0.0]
b = [1.0, 2.0]
omega = 0.25
centre = [0.0, 0.0]
[walls.material]
mu_s = 0.9
k_n = 2e5

[domain]
floor = false

[container]
kind = "drum"
radius = 1.5
"""
    import tomllib
    c = tp.Config.from_dict(tomllib.loads(text))
    assert len(c.walls) == 2 and c.walls[1].omega == 0.25 and c.walls[1].material.mu_s == 0.9
    wall_material = c.walls[1].material.resolve(c.material)
    assert (wall_material.mu_s, wall_material.k_n, wall_material.mu_d) == (0.9, 2e5, 0.4)  # the rest follows
    assert c.domain.floor is False and c.container.kind == "drum"
    assert c.all_walls[:2] == c.walls and len(c.all_walls) == 2 + 72


def test_set_reaches_walls_container_and_domain():
    c = _cfg(walls=[FLOOR_WALL, {"a": [0.5, 0.0], "b": [0.5, 1.0]}])
    d = c.with_values({"walls[1].omega": 2.0, "walls[0].material.mu_s": 0.3, "walls[0].material.mu_d": 0.3,
                       "container.kind": "box", "container.width": 2.5})
    assert d.walls[1].omega == 2.0 and d.walls[0].material.mu_s == 0.3 and d.walls[0].omega == 0.0
    assert d.container.kind == "box" and d.container.width == 2.5
    assert _cfg().with_values({"domain.periodic_x": 5.0}).domain.periodic_x == 5.0
    assert d.walls[1].a == (0.5, 0.0)  # the rest of the wall kept
    with pytest.raises(tp.ConfigError, match=r"^walls\[2\]: no such item: walls has 2"):
        c.with_values({"walls[2].omega": 1.0})
    with pytest.raises(tp.ConfigError, match=r"^walls: is a list: name an item by its index, e.g. walls\[0\]"):
        c.with_values({"walls.0.omega": 1.0})
    with pytest.raises(tp.ConfigError, match=r"^walls\[0\]\.spin: unknown key"):
        c.with_values({"walls[0].spin": 1.0})


def test_the_defaults_add_nothing():
    c = tp.Config()
    assert c.walls == () and c.all_walls == () and c.domain == Domain(True, 0.0)
    assert c.container == Container() and c.container.kind == "none"
    positions, radii = c.glued_discs
    assert positions.shape == (0, 2) and radii.shape == (0,)
    assert c.fixed_materials == ()


# ---- errors name their key ---------------------------------------------------------------------


WALL = {"a": [-1.0, 0.5], "b": [1.0, 0.5]}


@pytest.mark.parametrize("change, key", [
    (dict(walls=[WALL, WALL, {"a": [0.3, 0.2], "b": [0.3, 0.2]}]), "walls[2].b"),
    (dict(walls=[{"a": [math.nan, 0.0], "b": [1.0, 0.0]}]), "walls[0].a"),
    (dict(walls=[{"a": [0.0, 0.0], "b": [math.inf, 0.0]}]), "walls[0].b"),
    (dict(walls=[WALL | {"omega": math.inf}]), "walls[0].omega"),
    (dict(walls=[WALL | {"velocity": [math.nan, 0.0]}]), "walls[0].velocity"),
    (dict(walls=[WALL | {"centre": [0.0, math.inf]}]), "walls[0].centre"),
    (dict(walls=[WALL | {"remove_at": 0.0}]), "walls[0].remove_at"),
    (dict(walls=[WALL | {"remove_at": math.nan}]), "walls[0].remove_at"),
    (dict(walls=[WALL | {"material": {"mu_s": 0.1}}]), "walls[0].material.mu_d"),
    (dict(walls=[WALL | {"material": {"k_n": -1.0}}]), "walls[0].material.k_n"),
    (dict(walls=[WALL | {"material": {"rolling": "constant", "mu_r": 0.1}}]), "walls[0].material.rolling"),
    (dict(walls=[{"a": [0.0, 0.0]}]), "walls[0].b"),
    (dict(walls=[WALL | {"colour": 1}]), "walls[0].colour"),
    (dict(walls=[3.0]), "walls[0]"),
    (dict(walls=5), "walls"),
    (dict(container={"kind": "bucket"}), "container.kind"),
    (dict(container={"kind": "drum", "radius": 0.02}), "container.radius"),
    (dict(container={"kind": "drum", "radius": 4.0}), "container.radius"),  # below the floor
    (dict(container={"kind": "drum", "segments": 3}), "container.segments"),
    (dict(container={"kind": "drum", "centre": [3.0, 3.0]}), "deposition.drop_point"),
    (dict(container={"kind": "silo", "bottom": 0.5, "width": 0.5, "orifice": 0.6}), "container.orifice"),
    (dict(container={"kind": "silo", "bottom": 0.5, "width": 0.5, "orifice": 0.5}), "container.orifice"),
    (dict(container={"kind": "silo"}), "container.bottom"),  # on the floor: the orifice has nowhere to open
    (dict(container={"kind": "silo", "bottom": 0.5, "open_at": -1.0}), "container.open_at"),
    (dict(container={"kind": "box", "width": 0.04}), "container.width"),
    (dict(container={"kind": "box", "bottom": -1.0}), "container.bottom"),
    (dict(container={"kind": "box", "lid": True}), "deposition.drop_point"),  # the drop point above the lid
    (dict(container={"kind": "incline", "angle": 90.0}), "container.angle"),
    (dict(container={"kind": "incline", "length": math.inf}), "container.length"),
    (dict(container={"kind": "incline", "rough_diameter": 0.0}), "container.rough_diameter"),
    (dict(container={"material": {"k_n": 0.0}}), "container.material.k_n"),
    (dict(container={"x": math.nan}), "container.x"),
    (dict(domain={"periodic_x": -1.0}), "domain.periodic_x"),
    (dict(domain={"periodic_x": 0.1}), "domain.periodic_x"),  # under 3 cells of 0.05 + 0.004 m
    (dict(domain={"periodic_x": math.inf}), "domain.periodic_x"),
    (dict(domain={"floor": "no"}), "domain.floor"),
    (dict(walls=[{"a": [-1.0, 3.0], "b": [1.0, 3.0]}]), "deposition.drop_point"),  # through the drop point
])
def test_bad_geometry_names_its_key(change, key):
    with pytest.raises(tp.ConfigError) as err:
        _cfg(**change)
    message = str(err.value)
    assert message.startswith(key + ":"), message
    assert "\n" not in message


def test_the_smallest_periodic_length_is_allowed():
    assert _cfg(domain={"periodic_x": 3 * (0.05 + 0.004)}).domain.periodic_x == pytest.approx(0.162)


def test_a_wall_removed_at_inf_or_later_is_allowed_and_the_set_values_are_checked_too():
    c = _cfg(walls=[WALL | {"remove_at": 1e-3}]).with_values({"walls[0].remove_at": math.inf})
    assert c.walls[0].remove_at == math.inf
    with pytest.raises(tp.ConfigError, match=r"^walls\[0\]\.omega: must be a finite number"):
        c.with_values({"walls[0].omega": math.nan})


# ---- the time step over wall materials -----------------------------------------------------------


def test_a_stiff_wall_material_is_checked_like_the_floor():
    # m = 0.05 kg, k_n = 1e8: t_c = pi sqrt(m / k_n) = 7.025e-5 s, 7.0 steps of 1e-5 s (< 20)
    with pytest.raises(tp.ConfigError, match=r"^dt: dt = 1e-05 s is refused: only 7\.0 steps per collision"):
        _cfg(walls=[WALL | {"material": {"k_n": 1e8}}])
    with pytest.raises(tp.ConfigError, match=r"^dt: .*only 7\.0 steps per collision"):
        _cfg(container={"kind": "box", "material": {"k_n": 1e8}})
    c = _cfg(walls=[WALL | {"material": {"k_n": 1e6}}], dt=1e-6)
    rep = time_step_report(c)
    assert rep.collision_time == pytest.approx(math.pi * math.sqrt(0.05 / 1e6), rel=TOL)
    assert rep.collision_time < time_step_report(_cfg(dt=1e-6)).collision_time
    # a softer wall than the discs changes nothing
    soft = time_step_report(_cfg(walls=[WALL | {"material": {"k_n": 1e4}}]))
    assert soft == time_step_report(tp.Config())


def test_the_wall_materials_are_resolved_and_distinct():
    c = _cfg(walls=[WALL | {"material": {"mu_s": 0.6}}, WALL | {"a": [-1.0, 0.6], "material": {"mu_s": 0.6}}],
             container={"kind": "drum", "material": {"k_n": 2e5}})
    mats = c.fixed_materials
    assert len(mats) == 2 and mats[0].mu_s == 0.6 and mats[0].k_n == 1e5 and mats[1].k_n == 2e5
    rough = _cfg(container={"kind": "incline", "rough": True})
    assert rough.fixed_materials[-1] == rough.material  # a glued disc: the discs' material


# ---- the shapes ---------------------------------------------------------------------------------


@pytest.mark.parametrize("lid", [False, True])
def test_box_is_one_closed_chain_of_the_right_sizes(lid):
    segments = geometry.box(0.3, 0.2, width=0.8, height=0.6, lid=lid)
    assert len(segments) == (4 if lid else 3)
    for (_, end), (start, _) in zip(segments, segments[1:]):
        assert end == start  # consecutive sides meet
    if lid:
        assert segments[-1][1] == segments[0][0]  # closed
    lengths = [math.dist(a, b) for a, b in segments]
    assert lengths[:3] == pytest.approx([0.6, 0.8, 0.6], abs=TOL)
    if lid:
        assert lengths[3] == pytest.approx(0.8, abs=TOL)
    xs = [p[0] for s in segments for p in s]
    ys = [p[1] for s in segments for p in s]
    assert (min(xs), max(xs), min(ys), max(ys)) == pytest.approx((-0.1, 0.7, 0.2, 0.8), abs=TOL)


def test_a_box_on_the_floor_uses_the_floor_as_its_bottom():
    on_floor = _cfg(container={"kind": "box"}).all_walls
    assert len(on_floor) == 2 and all(w.a[0] == w.b[0] for w in on_floor)  # two side walls only
    no_floor = _cfg(container={"kind": "box"}, domain={"floor": False}).all_walls
    assert len(no_floor) == 3 and no_floor[1].a == (-0.5, 0.0) and no_floor[1].b == (0.5, 0.0)
    raised = _cfg(container={"kind": "box", "bottom": 1.0, "x": 2.0}).all_walls
    assert len(raised) == 3 and raised[1].a == (1.5, 1.0)


def test_silo_orifice_has_its_width_and_a_gate_until_open_at():
    c = _cfg(container=CONTAINERS["silo"])
    walls = c.all_walls
    assert len(walls) == 5
    left_floor, right_floor, gate = walls[1], walls[2], walls[4]
    assert math.dist(left_floor.b, right_floor.a) == pytest.approx(0.12, abs=TOL)
    assert (gate.a, gate.b) == (left_floor.b, right_floor.a)  # the gate spans the orifice
    assert gate.remove_at == 2.5 and all(w.remove_at == math.inf for w in walls[:4])
    assert left_floor.a == (-0.3, 0.5) and right_floor.b == (0.3, 0.5)
    assert (left_floor.b[0] + right_floor.a[0]) / 2 == pytest.approx(0.0, abs=TOL)  # centred
    opened = _cfg(container=CONTAINERS["silo"] | {"open_at": 0.0}).all_walls
    assert len(opened) == 4  # open from the start: no gate


def test_drum_polygon_has_its_vertices_on_the_radius_and_turns_about_its_centre():
    c = _cfg(container=CONTAINERS["drum"])
    walls = c.all_walls
    R, n, centre = 0.8, 48, np.array([0.2, 3.1])
    assert len(walls) == n
    for w in walls:
        assert np.linalg.norm(np.array(w.a) - centre) == pytest.approx(R, abs=TOL)
        assert w.centre == (0.2, 3.1) and w.omega == 0.5 and w.velocity == (0.0, 0.0)
    for w, nxt in zip(walls, walls[1:] + walls[:1]):
        assert w.b == nxt.a  # closed polygon
    # the wall's distance from the centre: R cos(pi / n) at mid-side, R at the vertices
    samples = np.array([np.array(w.a) + t * (np.array(w.b) - np.array(w.a))
                        for w in walls for t in np.linspace(0, 1, 41)])
    dist = np.linalg.norm(samples - centre, axis=1)
    assert dist.min() == pytest.approx(R * math.cos(math.pi / n), abs=TOL)
    assert dist.max() <= R + TOL
    assert geometry.drum_inner_radius(R, 72) == pytest.approx(R * (1 - 9.5177e-4), rel=1e-6)
    # with the default centre, the drum is about the drop point
    assert _cfg(container={"kind": "drum"}).all_walls[0].centre == (0.0, 3.0)


@pytest.mark.parametrize("angle", [30.0, -20.0, 0.0])
def test_incline_points_at_its_angle(angle):
    c = _cfg(container={"kind": "incline", "angle": angle, "length": 1.5, "x": 0.5, "bottom": 0.25})
    (wall,) = c.all_walls
    a, b = np.array(wall.a), np.array(wall.b)
    assert np.linalg.norm(b - a) == pytest.approx(1.5, abs=TOL)
    t = math.radians(angle)
    np.testing.assert_allclose((b - a) / 1.5, [math.cos(t), math.sin(t)], atol=TOL)
    assert min(a[1], b[1]) == pytest.approx(0.25, abs=TOL)  # the lower end at `bottom`
    assert (a[0] + b[0]) / 2 == pytest.approx(0.5, abs=TOL)  # centred at x


@pytest.mark.parametrize("angle", [25.0, -40.0])
def test_rough_bed_discs_touch_the_incline_line_and_each_other(angle):
    c = _cfg(container={"kind": "incline", "angle": angle, "length": 1.5, "rough": True,
                        "rough_diameter": 0.02})
    (wall,) = c.all_walls
    positions, radii = c.glued_discs
    assert len(radii) == 75 and positions.shape == (75, 2) and np.all(radii == 0.01)
    a, b = np.array(wall.a), np.array(wall.b)
    u = (b - a) / np.linalg.norm(b - a)
    normal = np.array([-u[1], u[0]])
    rel = positions - a
    np.testing.assert_allclose(rel @ normal, 0.01, atol=TOL)  # each touches the line, from above
    assert normal[1] > 0
    along = rel @ u
    assert along.min() >= 0.01 - TOL and along.max() <= 1.5 - 0.01 + TOL  # within the segment
    np.testing.assert_allclose(np.linalg.norm(np.diff(positions, axis=0), axis=1), 0.02, atol=TOL)
    for p in positions[[0, 37, -1]]:
        assert geometry.distance_to_segment(tuple(p), (wall.a, wall.b)) == pytest.approx(0.01, abs=TOL)


def test_all_walls_lists_the_own_walls_first_then_the_container_of_its_material():
    c = _cfg(walls=[WALL], container={"kind": "box", "bottom": 0.2, "height": 0.1, "material": {"mu_s": 0.7}})
    walls = c.all_walls
    assert walls[0] == c.walls[0] and len(walls) == 4
    assert all(isinstance(w, Wall) and w.material.mu_s == 0.7 for w in walls[1:])
    assert walls[1].material.resolve(c.material).mu_d == 0.4


# ---- walls in a periodic x (they have no periodic image) ---------------------------------------


@pytest.mark.parametrize("changes, key, words", [
    # the issue's drum: half of it at x < 0 let the discs fall through
    (dict(domain={"periodic_x": 1.0, "floor": False}, container={"kind": "drum", "radius": 0.3}),
     "container", "the drum's wall"),
    (dict(domain={"periodic_x": 2.0}, walls=[{"a": [1.0, 0.0], "b": [2.5, 0.5]}]), r"walls\[0\]", "crosses"),
    (dict(domain={"periodic_x": 2.0}, walls=[{"a": [-0.5, 0.0], "b": [-0.2, 0.5]}]), r"walls\[0\]", "outside"),
    (dict(domain={"periodic_x": 2.0}, walls=[{"a": [1.99, 0.0], "b": [1.99, 0.5]}]), r"walls\[0\]", "edge"),
    (dict(domain={"periodic_x": 2.0}, walls=[{"a": [1.5, 0.0], "b": [1.5, 0.5], "velocity": [0.1, 0.0]}]),
     r"walls\[0\]", "moves for ever"),
    (dict(domain={"periodic_x": 2.0}, walls=[{"a": [1.5, 0.0], "b": [1.7, 0.5], "centre": [1.7, 0.0],
                                             "omega": 1.0}]), r"walls\[0\]", "turns past x = L"),
])
def test_walls_that_cross_or_leave_the_periodic_x_are_refused(changes, key, words):
    changes.setdefault("deposition", {"drop_point": [1.0, 0.6]})
    if changes["domain"]["periodic_x"] == 1.0:
        changes["deposition"] = {"drop_point": [0.0, 0.6]}
    with pytest.raises(tp.ConfigError, match=rf"^{key}: .*periodic_x") as info:
        _cfg(**changes)
    assert "\n" not in str(info.value), words


PERIODIC_CONTAINERS = {  # each kind of container, at the drop point's x unless it sets its own
    "box": {"kind": "box", "width": 0.8, "height": 0.6},
    "box_with_lid": {"kind": "box", "width": 0.8, "height": 1.0, "lid": True},
    "silo": {"kind": "silo", "bottom": 0.2, "width": 0.8, "height": 0.8, "orifice": 0.1, "open_at": 1.0},
    "incline": {"kind": "incline", "length": 1.0, "angle": 20.0, "rough": True},
    "drum": {"kind": "drum", "radius": 0.3, "centre": [0.0, 0.6], "omega": 1.0},
}


@pytest.mark.parametrize("kind", sorted(PERIODIC_CONTAINERS))
def test_every_container_kind_across_x_0_of_a_periodic_x_is_refused_and_inside_accepted(kind):
    """Each kind of container, its walls across x = 0 (the drop point at x = 0): refused, naming
    container; moved to the middle of [0, L): accepted, with all its walls inside."""
    floor = kind != "drum"
    container = dict(PERIODIC_CONTAINERS[kind])
    with pytest.raises(tp.ConfigError, match=r"^container: the .*'s wall \d+ reaches x from .*periodic_x = 2") as info:
        _cfg(domain={"periodic_x": 2.0, "floor": floor}, deposition={"drop_point": [0.0, 0.6]}, container=container)
    assert "\n" not in str(info.value)
    if kind == "drum":
        container["centre"] = [1.0, 0.6]
    c = _cfg(domain={"periodic_x": 2.0, "floor": floor}, deposition={"drop_point": [1.0, 0.6]}, container=container)
    xs = np.array([[w.a[0], w.b[0]] for w in c.all_walls])
    assert len(xs) and xs.min() > 0 and xs.max() < 2.0


def test_the_issues_drum_in_a_periodic_x_is_one_line_and_writes_nothing(tmp_path, capsys):
    """The issue's command: before, exit 0 and 17 of 20 discs fallen through the drum's half at x < 0."""
    from taichi_pile.cli import main

    out = tmp_path / "run"
    assert main(["run", "--set", "deposition.n_discs=30", "deposition.drop_point=[0,0.6]", "deposition.jitter=0.005",
                 "output.movie=false", "domain.periodic_x=1.0", "container.kind=drum", "container.radius=0.3",
                 "domain.floor=false", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    lines = [line for line in err.splitlines() if line.startswith("taichi-pile: error:")]
    assert len(lines) == 1 and "Traceback" not in err, err
    assert re.match(r"taichi-pile: error: container: the drum's wall \d+ reaches x from ", lines[0]), lines[0]
    assert "periodic_x = 1" in lines[0] and not out.exists()


def test_walls_and_containers_inside_the_periodic_x_are_accepted():
    c = _cfg(domain={"periodic_x": 2.0}, deposition={"drop_point": [1.0, 0.6]},
             container={"kind": "box", "width": 0.8, "height": 0.6},
             walls=[{"a": [0.3, 0.0], "b": [0.6, 0.4], "velocity": [0.1, 0.0], "remove_at": 2.0}])
    assert len(c.all_walls) == 3
    drum = _cfg(domain={"periodic_x": 1.0, "floor": False}, deposition={"drop_point": [0.5, 0.6]},
                container={"kind": "drum", "radius": 0.3, "omega": 1.0})
    assert drum.container.kind == "drum"
