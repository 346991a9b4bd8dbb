"""The hopper (container.kind = "hopper") and the filling protocol (deposition.release = "fill"):
the shape's walls join up, each bad key is named, the placement is non-overlapping, inside its
region and seeded, too many discs are refused in one line, and a small hopper discharges onto
the floor below it, where its discs form a pile."""

import math
import time

import numpy as np
import pytest

import taichi_pile as tp
from taichi_pile import geometry
from taichi_pile.config import Container
from taichi_pile.config.containers import HOPPER_DEFAULTS
from taichi_pile.experiments.deposition import fill_plan, release_plan

TOL = 1e-12
BIDISPERSE = {"distribution": "choice", "values": [0.0069, 0.0089]}  # Zuriguel et al.'s discs
HOPPER = {"kind": "hopper", "width": 0.5, "height": 0.6, "orifice": 0.05, "angle": 60.0,
          "channel": 0.03, "bottom": 0.3, "x": 0.1, "open_at": 1.5}


def _cfg(n_discs=1000, container=HOPPER, seed=0, **deposition):
    return tp.Config().replace(seed=seed, container=container,
                               deposition={"n_discs": n_discs, "release": "fill", "diameters": BIDISPERSE,
                                           **deposition})


# ---- the shape ----------------------------------------------------------------------------------


def test_the_hopper_walls_join_up_from_the_top_to_the_channel_and_the_gate_spans_the_outlet():
    x, y0, w, h, o, angle, c = 0.1, 0.3, 0.5, 0.6, 0.05, 60.0, 0.03
    walls, gate = geometry.hopper(x, y0, w, h, o, angle, c)
    assert len(walls) == 6
    left, right = walls[:3], walls[3:]
    funnel = (w - o) / 2 * math.tan(math.radians(angle))
    outlet = y0 + c
    for side, chain in ((-1, left), (1, right)):
        for (_, end), (start, _) in zip(chain, chain[1:]):
            assert end == start  # each side is one chain
        (top, shoulder), (_, edge), (_, foot) = chain
        assert top[0] == shoulder[0] == pytest.approx(x + side * w / 2, abs=TOL)  # side walls vertical
        assert top[1] - shoulder[1] == pytest.approx(h, abs=TOL)
        assert edge == pytest.approx((x + side * o / 2, outlet), abs=TOL)  # the funnel ends at the outlet
        assert shoulder[1] - edge[1] == pytest.approx(funnel, abs=TOL)
        slope = math.degrees(math.atan2(shoulder[1] - edge[1], abs(shoulder[0] - edge[0])))
        assert slope == pytest.approx(angle, abs=1e-9)  # from horizontal
        assert foot == pytest.approx((x + side * o / 2, y0), abs=TOL)  # the channel: vertical, c long
    assert gate == (left[1][1], right[1][1])  # the gate spans the outlet, edge to edge
    assert math.dist(*gate) == pytest.approx(o, abs=TOL)
    no_channel, _ = geometry.hopper(x, y0, w, h, o, angle, 0.0)
    assert len(no_channel) == 4 and no_channel[1][1] == pytest.approx((x - o / 2, y0), abs=TOL)


def test_the_configured_hopper_has_its_gate_last_until_open_at_and_none_at_0():
    c = _cfg(n_discs=10)
    walls = c.all_walls
    assert len(walls) == 7
    gate = walls[-1]
    assert gate.remove_at == 1.5 and all(w.remove_at == math.inf for w in walls[:-1])
    assert (gate.a, gate.b) == (walls[1].b, walls[4].b)
    assert len(_cfg(n_discs=10, container=HOPPER | {"open_at": 0.0}).all_walls) == 6


def test_unset_keys_take_the_hopper_defaults_and_a_default_hopper_is_valid():
    c = tp.Config().replace(container={"kind": "hopper"}, deposition={"diameters": BIDISPERSE})
    hopper = c.container
    assert {k: hopper.value(k) for k in HOPPER_DEFAULTS} == HOPPER_DEFAULTS
    assert (hopper.value("width"), hopper.value("orifice"), hopper.value("angle")) == (0.5, 0.05, 60.0)
    assert hopper.channel == 0.03 and hopper.height == 1.0
    walls = c.all_walls
    assert walls[0].a == pytest.approx((-0.25, 0.4 + 0.03 + 0.225 * math.sqrt(3) + 1.0), abs=TOL)
    # the other kinds keep theirs
    box = Container(kind="box")
    assert (box.value("width"), box.value("bottom"), box.value("open_at")) == (1.0, 0.0, math.inf)


def test_a_hopper_round_trips_through_toml(tmp_path):
    c = _cfg(n_discs=100, container={"kind": "hopper", "orifice": 0.04})
    path = tmp_path / "h.toml"
    c.to_toml(path)
    back = tp.Config.from_toml(path)
    assert back == c and back.all_walls == c.all_walls
    assert back.container.width is None and back.container.value("width") == 0.5


# ---- bad input ----------------------------------------------------------------------------------


@pytest.mark.parametrize("container, deposition, key", [
    (HOPPER | {"orifice": 0.5}, {}, "container.orifice"),  # as wide as the top
    (HOPPER | {"orifice": 0.6}, {}, "container.orifice"),
    (HOPPER | {"orifice": 0.0085}, {}, "container.orifice"),  # narrower than the 8.9 mm disc
    (HOPPER | {"angle": 5.0}, {}, "container.angle"),
    (HOPPER | {"angle": 88.0}, {}, "container.angle"),
    (HOPPER | {"angle": math.nan}, {}, "container.angle"),
    (HOPPER | {"bottom": 0.0}, {}, "container.bottom"),  # on the floor: no room for the pile
    (HOPPER | {"channel": -0.01}, {}, "container.channel"),
    (HOPPER | {"channel": math.inf}, {}, "container.channel"),
    (HOPPER | {"width": 0.008}, {}, "container.width"),
    (HOPPER | {"lid": True}, {}, "container.lid"),
    (HOPPER | {"open_at": -1.0}, {}, "container.open_at"),
    ({"kind": "none"}, {}, "deposition.release"),  # nothing to fill
    ({"kind": "incline"}, {}, "deposition.release"),
    (HOPPER, {"release": "all"}, "deposition.release"),
])
def test_bad_hopper_or_fill_input_names_its_key_in_one_line(container, deposition, key):
    with pytest.raises(tp.ConfigError) as err:
        _cfg(n_discs=10, container=container, **deposition)
    message = str(err.value)
    assert message.startswith(key + ":"), message
    assert "\n" not in message


def test_a_hopper_without_the_floor_may_stand_at_0():
    c = tp.Config().replace(container=HOPPER | {"bottom": 0.0}, domain={"floor": False},
                            deposition={"diameters": BIDISPERSE})
    assert min(min(w.a[1], w.b[1]) for w in c.all_walls) == pytest.approx(0.0, abs=TOL)


# ---- the placement ------------------------------------------------------------------------------


def _no_overlap_and_inside(cfg, positions, diameters):
    r = diameters / 2
    gap = np.hypot(*(positions[:, None, :] - positions[None, :, :]).transpose(2, 0, 1)) - r[:, None] - r[None, :]
    np.fill_diagonal(gap, np.inf)
    assert gap.min() > 0  # no two discs overlap
    for w in cfg.all_walls:  # no disc touches a wall (the gate included)
        d = np.array([geometry.distance_to_segment(tuple(p), w.segment) for p in positions])
        assert np.all(d >= r - 1e-12)
    return gap


def test_fill_places_the_discs_apart_inside_the_hopper_above_its_gate():
    cfg = _cfg(n_discs=1000)
    positions, diameters = fill_plan(cfg)
    assert positions.shape == (1000, 2) and np.all(np.isfinite(positions))
    np.testing.assert_array_equal(diameters, release_plan(cfg)[0])  # the seeded sizes, in drop order
    _no_overlap_and_inside(cfg, positions, diameters)
    region = cfg.container.fill_region(cfg.deposition.drop_point)
    gate_y = cfg.all_walls[-1].a[1]
    assert np.all(positions[:, 1] - diameters / 2 >= gate_y)  # above the gate
    assert np.all(positions[:, 1] + diameters / 2 <= region[:, 1].max())  # below the side walls' top
    assert np.all(np.abs(positions[:, 0] - 0.1) + diameters / 2 <= 0.25)
    # spread over the whole region, not heaped at one end: the mean height is near its middle
    assert abs(positions[:, 1].mean() - (gate_y + region[:, 1].max()) / 2) < 0.15


def test_fill_is_deterministic_with_the_seed():
    a, da = fill_plan(_cfg(n_discs=500, seed=3))
    b, db = fill_plan(_cfg(n_discs=500, seed=3))
    c, _ = fill_plan(_cfg(n_discs=500, seed=4))
    np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(da, db)
    assert not np.allclose(a, c)


def test_3000_discs_place_in_well_under_a_second():
    cfg = tp.Config().replace(container={"kind": "hopper"},
                              deposition={"n_discs": 3000, "release": "fill", "diameters": BIDISPERSE})
    t0 = time.perf_counter()
    positions, diameters = fill_plan(cfg)
    seconds = time.perf_counter() - t0
    assert np.all(np.isfinite(positions)) and seconds < 1.0, seconds
    _no_overlap_and_inside(cfg, positions[::3], diameters[::3])


@pytest.mark.parametrize("container", [
    {"kind": "silo", "width": 0.3, "height": 0.3, "bottom": 0.2, "orifice": 0.05, "open_at": 1.0},
    {"kind": "box", "width": 0.3, "height": 0.3},
    {"kind": "drum", "radius": 0.2, "centre": [0.0, 0.5]},
])
def test_fill_fills_the_other_containers_too(container):
    cfg = _cfg(n_discs=300, container=container)
    positions, diameters = fill_plan(cfg)
    _no_overlap_and_inside(cfg, positions, diameters)
    region = cfg.container.fill_region(cfg.deposition.drop_point)
    assert np.all(positions[:, 1] - diameters / 2 >= region[:, 1].min() - TOL)
    assert np.all(positions[:, 1] + diameters / 2 <= region[:, 1].max() + TOL)


def test_too_many_discs_are_refused_in_one_line_naming_n_discs_and_the_capacity(tmp_path):
    # far too many: more area than any random placement covers, refused before placing one
    cfg = _cfg(n_discs=200_000, container={"kind": "hopper"})
    t0 = time.perf_counter()
    with pytest.raises(tp.ConfigError) as err:
        fill_plan(cfg)
    assert time.perf_counter() - t0 < 1.0
    message = str(err.value)
    assert message.startswith("deposition.n_discs: 200000 discs") and "\n" not in message
    capacity = int(message.split("about ")[1].split()[0])
    assert 5000 < capacity < 12000  # 0.547 of the region's 0.61 m^2 over the mean disc's 4.98e-5 m^2
    # a few too many for a small silo: the placement gives up after its bounded tries
    small = {"kind": "silo", "width": 0.1, "height": 0.1, "bottom": 0.2, "orifice": 0.03, "open_at": 1.0}
    cfg = tp.Config().replace(container=small, deposition={"n_discs": 17, "release": "fill",
                                                           "diameters": {"distribution": "mono", "value": 0.02}})
    t0 = time.perf_counter()
    refused = r"^deposition\.n_discs: 17 discs do not fit the silo's fill region \(0\.01 m\^2\): random placement"
    with pytest.raises(tp.ConfigError, match=refused) as err:
        fill_plan(cfg)
    assert time.perf_counter() - t0 < 5.0
    placed = int(str(err.value).split("only ")[1].split()[0])
    assert 8 <= placed < 17
    # the run is refused the same way, before anything is written
    with pytest.raises(tp.ConfigError, match=r"^deposition\.n_discs: "):
        tp.deposit(cfg, out=tmp_path / "run", progress=False)
    assert not (tmp_path / "run").exists()


def test_fill_onto_an_old_pile_is_refused_before_anything_is_read(tmp_path):
    with pytest.raises(tp.RunError, match=r"^start_from: cannot be combined with deposition\.release = 'fill'"):
        tp.deposit(_cfg(n_discs=10), out=tmp_path / "run", progress=False, start_from=tmp_path / "no_such_run")
    assert not (tmp_path / "run").exists()


# ---- a run --------------------------------------------------------------------------------------


def test_a_small_hopper_holds_its_discs_until_open_at_then_they_pile_on_the_floor(tmp_path):
    """150 discs of 6.9 and 8.9 mm filled into a hopper 0.2 m wide, its outlet 0.05 m (6 large
    diameters), its channel's lower end 0.1 m above the floor; the gate opens at 0.2 s."""
    open_at, bottom, channel = 0.2, 0.1, 0.02
    cfg = tp.Config().replace(
        seed=1,
        deposition={"n_discs": 150, "release": "fill", "diameters": BIDISPERSE, "final_settle_max": 1.5,
                    "settle_energy": 1e-7},
        container={"kind": "hopper", "width": 0.2, "height": 0.1, "orifice": 0.05, "angle": 60.0,
                   "channel": channel, "bottom": bottom, "open_at": open_at},
        output={"snapshot_every": 0.02, "movie": False})
    run = tp.deposit(cfg, out=tmp_path / "run", progress=False)
    gate_y = bottom + channel
    first = run.snapshots[0]
    planned, diameters = fill_plan(cfg)
    assert first.time == 0.0 and first.n_discs == 150
    # all placed at once, at rest (the frames keep float32)
    np.testing.assert_allclose(first.position, planned, rtol=0, atol=1e-6)
    np.testing.assert_allclose(first.radius, diameters / 2, rtol=1e-6)
    assert np.all(first.velocity == 0.0)
    before = [s for s in run.snapshots if s.time < open_at - 1e-9]
    after = [s for s in run.snapshots if s.time > open_at + 1e-9]
    assert len(before) >= 5 and len(after) >= 5
    for s in before:  # held by the gate: no centre below it, the gate present
        assert s.position[:, 1].min() > gate_y and s.wall_active[-1]
    assert not any(s.wall_active[-1] for s in after)
    # the discs pass the outlet: some are below the channel's lower end 0.1 s after the opening,
    # all of them at the end
    times = np.array([s.time for s in after])
    passed = np.array([int(np.sum(s.position[:, 1] < bottom)) for s in after])
    assert passed[times <= open_at + 0.1 + 1e-9][-1] > 0 and passed[-1] == 150
    # at a steady rate (20 % to 80 % out) of the order of the 2D Beverloo law's, N/s = C phi sqrt(g)
    # (D - k d)^(3/2) / (pi d^2 / 4) with k = 1.5 and C = 1, phi = 0.8 (372 discs/s here); the
    # measured rate is some 330 discs/s
    t20, t80 = np.interp([30, 120], passed, times)
    d = 0.0079  # the mean diameter
    beverloo = 0.8 * math.sqrt(9.81) * (0.05 - 1.5 * d) ** 1.5 / (math.pi * d * d / 4)
    assert 0.4 < (90 / (t80 - t20)) / beverloo < 1.5
    final = run.final
    summary = run.summary
    assert summary["settled"] and summary["simulated_time"] > open_at  # settled after the opening
    # mass conserved: every disc is there, none below the floor, none lost in the hopper
    assert final.n_discs == 150 and sorted(final.order.tolist()) == list(range(150))
    assert np.all(np.isfinite(final.position))
    assert np.all(final.position[:, 1] - final.radius > -0.1 * final.radius)
    assert np.all(final.position[:, 1] + final.radius < bottom)
    # a pile on the flat base: discs on the floor, heaped several diameters high under the outlet
    assert abs(np.min(final.position[:, 1] - final.radius)) < 0.1 * 0.0069
    height = float(np.max(final.position[:, 1] + final.radius))
    assert 3 * 0.0089 < height < bottom
    assert abs(np.average(final.position[:, 0], weights=final.mass)) < 0.02  # under the outlet at x = 0
    # the movie frames the hopper and its pile, not the unused drop point 3 m up, and its speed
    # scale is the fall from the hopper's top (0.35 m: 2.62 m/s), not from the drop point
    from taichi_pile.viz.camera import View

    view = View.for_snapshots(final, width=200, config=cfg, wall_frames=[first])
    top = cfg.container.top()
    assert top == pytest.approx(0.1 + 0.02 + 0.075 * math.sqrt(3) + 0.1, abs=TOL)
    assert view.speed_max == pytest.approx(math.sqrt(2 * 9.81 * top), rel=1e-9)
    assert top <= view.camera.y1 < 1.5 * top
