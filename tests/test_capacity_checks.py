"""Limits the engine has, checked before anything is allocated or written, each refusal one
line naming the key: its wall and wall-material tables (config.MAX_WALLS, MAX_WALL_MATERIALS),
the memory of a world against the fixed bound and against this machine, and a rolling
resistance that alone makes dt unstable."""

import subprocess
import sys

import pytest

import taichi_pile as tp
from taichi_pile import processes
from taichi_pile.config import MAX_WALL_MATERIALS, MAX_WALLS


def test_a_drum_of_more_segments_than_the_engine_holds_is_refused():
    with pytest.raises(tp.ConfigError, match=rf"^container\.segments: must be at most {MAX_WALLS}, got 2000"):
        tp.Config().replace(container={"kind": "drum", "segments": 2000, "radius": 0.5})


def test_more_walls_than_the_engine_holds_are_refused():
    walls = [{"a": [0.01 * k, 1.0], "b": [0.01 * k + 0.005, 1.0]} for k in range(MAX_WALLS + 1)]
    with pytest.raises(tp.ConfigError, match=rf"^walls: {MAX_WALLS + 1} walls .* at most {MAX_WALLS} walls"):
        tp.Config().replace(walls=walls)


def test_more_wall_materials_than_the_engine_holds_are_refused_naming_the_wall():
    walls = [{"a": [0.01 * k, 1.0], "b": [0.01 * k + 0.005, 1.0], "material": {"mu_s": 0.1 + 0.01 * k, "mu_d": 0.05}}
             for k in range(MAX_WALL_MATERIALS + 1)]
    with pytest.raises(tp.ConfigError, match=rf"^walls\[{MAX_WALL_MATERIALS}\]\.material: {MAX_WALL_MATERIALS + 1} "
                                             rf"distinct wall materials"):
        tp.Config().replace(walls=walls)
    tp.Config().replace(walls=walls[:MAX_WALL_MATERIALS])  # as many as the table holds


def test_a_rough_bed_counts_in_the_memory_bound():
    # a rough incline 2 km long of 0.1 mm glued discs: 2e7 discs the world starts with
    with pytest.raises(tp.ConfigError, match=r"^container\.rough_diameter: .* glued discs of the rough bed"):
        tp.Config().replace(container={"kind": "incline", "rough": True, "rough_diameter": 1e-4,
                                       "angle": 0.0, "length": 2000.0},
                            deposition={"n_discs": 10})


def test_a_world_larger_than_this_machine_is_refused_before_taichi_allocates_it():
    total = processes.physical_memory()
    cfg = tp.Config()
    n = int(total / cfg.numerics.bytes_per_disc()) + 1  # within the fixed 32 GiB bound on a small machine
    code = (f"import taichi_pile as tp\ntry:\n    tp.Simulation(tp.Config(), capacity={n})\n"
            f"except tp.CapacityError as e:\n    print('REFUSED', e)\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    assert f"REFUSED capacity: {n} discs need about" in out.stdout and "of this machine's" in out.stdout


def test_a_rolling_resistance_that_alone_breaks_the_time_step_names_mu_r():
    with pytest.raises(tp.ConfigError, match=r"^material\.mu_r: 1000000\.0 is refused: the constant rolling"):
        tp.Config().replace(rotation=True, material={"rolling": "constant", "mu_r": 1e6})
