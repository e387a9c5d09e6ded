"""Suite-wide: no persistent JAX compilation cache. The commands turn it on by default (experiments.config); in the
suite, many tests compile identical programs in one process, and reading such an entry back crashed XLA:CPU once in
executable deserialization (a segfault in ``compilation_cache.get_executable_and_time``, 2026-12-15, a cache shared
with a concurrent run). Tests compile fresh instead, as on a clean CI machine."""

import pytest

from experiments import config as cfg_lib


@pytest.fixture(autouse=True, scope="session")
def _no_persistent_compilation_cache():
    saved = cfg_lib.DEFAULT_COMPILATION_CACHE
    cfg_lib.DEFAULT_COMPILATION_CACHE = ""
    yield
    cfg_lib.DEFAULT_COMPILATION_CACHE = saved
