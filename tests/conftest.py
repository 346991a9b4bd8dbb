"""One Taichi runtime per test session (re-initialising recompiles every kernel)."""

import pytest

import taichi_pile as tp


@pytest.fixture(scope="session", autouse=True)
def taichi_runtime(tmp_path_factory):
    return tp.init(arch="cpu", precision="f64",
                   offline_cache_dir=str(tmp_path_factory.mktemp("ti_cache")))
