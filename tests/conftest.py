"""One Taichi runtime per test session, and small worlds that are reset instead of rebuilt
(each new Simulation compiles its kernels; a reset one does not)."""

import os
import warnings

import pytest

import taichi_pile as tp
from taichi_pile.engine.simulation import structure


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
