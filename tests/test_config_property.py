"""Property: any configuration either builds and runs, or is refused with one ConfigError that
names a dotted key. Values are drawn for every key of tp.Config().to_dict(): NaN, inf,
negative, zero, huge, wrong types, unknown keys, and plausible numbers near the defaults.
Run with -s to see how many configurations were tried and refused."""

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import taichi_pile as tp


def dotted_keys(d, prefix=""):
    for key, value in d.items():
        yield prefix + key
        if isinstance(value, dict):
            yield from dotted_keys(value, f"{prefix}{key}.")


DEFAULTS = tp.Config().to_dict()
KEYS = list(dotted_keys(DEFAULTS))
UNKNOWN = ["nonsense", "material.bogus", "deposition.diameters.mean", "output.movie.on"]


def default_of(key):
    node = DEFAULTS
    for part in key.split("."):
        node = node.get(part) if isinstance(node, dict) else None
    return node


SPECIAL = [math.nan, math.inf, -math.inf, 0, 0.0, -1, -1e-3, 1e300, 1e-300, 10**9, 2**63, -(2**63)]
values = st.one_of(
    st.sampled_from(SPECIAL),
    st.floats(allow_nan=True, allow_infinity=True),
    st.integers(-10**12, 10**12),
    st.booleans(),
    st.none(),
    st.text(max_size=6),
    st.sampled_from(["paper", "mono", "uniform", "list", "choice", "settled", "interval", "serial",
                     "parallel", "auto", "order", "speed", "velocity", "position", "gear5", "cpu"]),
    st.lists(st.one_of(st.floats(allow_nan=True), st.integers(-5, 5)), max_size=3),
    st.dictionaries(st.sampled_from(["a", "value", "min"]), st.integers(-3, 3), max_size=2),
)


@st.composite
def changes(draw):
    """One to three keys, each a drawn value, or its default scaled by a factor near 1 or far
    from it (zero, negative, huge)."""
    keys = draw(st.lists(st.sampled_from(KEYS + UNKNOWN), min_size=1, max_size=3, unique=True))
    out = {}
    for key in keys:
        default = default_of(key)
        kind = draw(st.sampled_from(["near", "near", "far", "any"]))
        if isinstance(default, (int, float)) and not isinstance(default, bool) and kind != "any":
            near, far = [0.5, 0.9, 1.0, 1.1, 2.0], [0.0, -1.0, 10.0, 1e3, 1e12]
            value = type(default)(default * draw(st.sampled_from(near if kind == "near" else far)))
        elif isinstance(default, bool) and kind == "near":
            value = draw(st.booleans())
        else:
            value = draw(values)
        out[key] = value
    return out


COUNT = {"tried": 0, "refused": 0, "ran": 0}
NAMES = set(KEYS) | {"config"}


def named_key(message, given):
    """The dotted key a ConfigError message starts with: a key of the configuration (an
    item of a list counts as its list), or a key given (an unknown one, or one inside a
    table given as a value)."""
    key = message.split(":", 1)[0]
    base = key.split("[", 1)[0]
    return base in NAMES or any(key == g or key.startswith(g + ".") for g in given)


@settings(max_examples=400, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
@given(change=changes())
def test_any_configuration_builds_and_runs_or_names_a_key(make_sim, change):
    COUNT["tried"] += 1
    try:
        cfg = tp.Config().with_values(change)
    except tp.ConfigError as exc:
        COUNT["refused"] += 1
        assert named_key(str(exc), change), f"{change}: {exc}"
        assert "\n" not in str(exc)
        return
    # a Config that exists can run: two discs from its release plan, 100 steps. The kernels'
    # structure (capacity, neighbour and contact capacities) is fixed so that the pool of
    # compiled worlds is reused; the values drawn for them were validated above.
    run_cfg = cfg.replace(numerics={"max_contacts": 16, "max_neighbours": 48})
    sim = make_sim(run_cfg, capacity=4)
    dep = cfg.deposition
    rng = np.random.default_rng([cfg.seed, 0])
    x0, h0 = dep.drop_point
    for k, d in enumerate(dep.diameters.sample(2, rng)):
        sim.add_disc((x0 + k * 1.01 * dep.diameters.largest, h0), d / 2)
    sim.advance(100)
    s = sim.snapshot()
    assert sim.step_count == 100 and s.n_discs == 2
    assert np.all(np.isfinite(s.position)) and np.all(np.isfinite(s.velocity))
    COUNT["ran"] += 1


def test_report_the_count():
    """Runs after the property (file order): it must have tried configurations of both kinds."""
    print(f"\nconfiguration property: {COUNT['tried']} tried, {COUNT['refused']} refused, "
          f"{COUNT['ran']} built and ran 100 steps")
    if COUNT["tried"] == 0:
        pytest.skip("the property test was deselected")
    assert COUNT["refused"] > 0 and COUNT["ran"] > 0
