"""One Taichi runtime per test session, and small worlds that are reset instead of rebuilt
(each new Simulation compiles its kernels; a reset one does not)."""

import os
import warnings

import numpy as np
import pytest

import taichi_pile as tp
from taichi_pile.engine import grid, kernel_mode
from taichi_pile.engine.kernel_mode import structure

# The parallel kernel cuts the discs into blocks of at least BLOCK_MIN (1,024) discs, so that a
# test world of a few hundred discs would be one block, and the code of the pairs across two
# blocks would go untested. Here every block holds as few discs as 32 blocks allow: worlds
# of up to 32 discs have full lists (a block a disc), larger ones both kinds of pairs.
kernel_mode.BLOCK_MIN = 1
# Likewise the half lists are built in regions of at least REGION_MIN discs, each packed in turn:
# here a world of more than 32 discs has several
grid.REGION_MIN = 1


def listed_entries(sim, pairs) -> int:
    """How many list entries the pairs (i, j), i < j, make: one in half lists, and in the
    parallel lists two for a pair whose discs lie in two blocks (grid.py)."""
    pairs = np.asarray(pairs).reshape(-1, 2)
    if not sim.grid.blocks:
        return len(pairs)
    size = sim.grid.block_size_for(sim.n_discs)
    return len(pairs) + int(np.count_nonzero(pairs[:, 0] // size != pairs[:, 1] // size))


@pytest.fixture(scope="session", autouse=True)
def taichi_runtime(tmp_path_factory):
    # a persistent kernel cache makes re-runs fast; a fresh checkout compiles once
    cache = os.environ.get("TAICHI_PILE_CACHE") or str(tmp_path_factory.mktemp("ti_cache"))
    return tp.init(arch="cpu", precision="f64", offline_cache_dir=cache)


@pytest.fixture(scope="session")
def _sim_pool():
    return {}


@pytest.fixture
def make_sim(_sim_pool):
    """make_sim(cfg, capacity=8): an empty Simulation for cfg, reusing compiled kernels."""
    return lambda cfg=None, capacity=8: pooled_sim(_sim_pool, cfg, capacity)


def pooled_sim(pool, cfg=None, capacity=8):
    """An empty Simulation for cfg from `pool` (reset, not recompiled), or a new one put there."""
    cfg = cfg if cfg is not None else tp.Config()
    key = tuple(structure(cfg, capacity).items())
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        if key in pool:
            return pool[key].reset(cfg)
        sim = tp.Simulation(cfg, capacity=capacity)
        pool[key] = sim
        return sim


def config(**changes):
    """tp.Config() with nested changes, for tests."""
    return tp.Config().replace(**changes)


def small_deposition(out, n_discs: int, drop_height: float):
    """A small, quick deposition written to `out` (no movie): n_discs of 2-4 cm from drop_height."""
    cfg = config(deposition={"n_discs": n_discs, "drop_point": [0.0, drop_height], "interval": 0.05,
                             "jitter": 0.02, "diameters": {"min": 0.02, "max": 0.04}},
                 output={"snapshot_every": 0.05, "movie": False})
    return tp.deposit(cfg, out=out, progress=False)
