"""Suite-wide settings.

* No persistent JAX compilation cache. The commands turn it on by default (experiments.common.config); tests
  compile fresh, as on a clean CI machine, and no two test processes share cache entries.
* Synchronous CPU execution (``jax_cpu_enable_async_dispatch=False``), set before any computation: with XLA:CPU's
  asynchronous dispatch, test processes hung now and then at the first host read of a result (every XLA thread
  idle, the completion never signalled; docs/benchmarks.md, "An intermittent XLA:CPU hang").
* Test placement for ``pytest -n 2`` (pytest-xdist, ``--dist loadgroup``): a test that uses a session-scoped fixture
  (a compiled env or kernel) runs in the worker that owns that fixture, so each is compiled once; every other test
  stays with the rest of its file (module fixtures compiled once).
"""

import jax
import pytest

jax.config.update("jax_cpu_enable_async_dispatch", False)

from experiments.common import config as cfg_lib  # noqa: E402


@pytest.fixture(autouse=True, scope="session")
def _no_persistent_compilation_cache():
    saved = cfg_lib.enable_compilation_cache
    cfg_lib.enable_compilation_cache = lambda path: None
    yield
    cfg_lib.enable_compilation_cache = saved


def pytest_collection_modifyitems(config, items):
    for item in items:
        info = getattr(item, "_fixtureinfo", None)
        shared = sorted(
            name
            for name, defs in (info.name2fixturedefs.items() if info else ())
            if defs and defs[-1].scope == "session" and not name.startswith("_")
        )
        item.add_marker(pytest.mark.xdist_group(shared[0] if shared else item.nodeid.split("::")[0]))
