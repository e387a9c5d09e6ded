"""``envs.xla_cpu``: importing ``envs`` widens XLA:CPU's intra-op pool, so that two batched Cholesky factorisations
running at once (what deadlocked a 2-core machine) finish; a pool size the user set is kept."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

from envs import xla_cpu

REPO = Path(__file__).resolve().parents[2]

# Two independent batched Cholesky factorisations in one program, run 40 times (on a 2-core machine with XLA's
# default pool of 2 threads this never finished: both workers wait in jaxlib's ParallelBatchMap), then the number of
# XLA:CPU intra-op threads ("tf_XLAEigen").
PROGRAM = """
import os
import envs  # noqa: F401  (widens the pool before JAX starts its CPU client)
import jax, jax.numpy as jnp
def spd(key):
    a = jax.random.normal(key, (2048, 35, 35))
    return a @ jnp.swapaxes(a, -1, -2) + 35 * jnp.eye(35)
@jax.jit
def two_at_once(key):
    k0, k1 = jax.random.split(key)
    return jnp.linalg.cholesky(spd(k0)).sum() + jnp.linalg.cholesky(spd(k1)).sum()
for i in range(40):
    two_at_once(jax.random.PRNGKey(i)).block_until_ready()
names = [open(f"/proc/self/task/{t}/comm").read().strip() for t in os.listdir("/proc/self/task")]
print("pool", names.count("tf_XLAEigen"), os.environ.get("PJRT_NPROC"))
"""


def _run(**env: str) -> str:
    base = {k: v for k, v in os.environ.items() if k not in (xla_cpu.POOL_VARIABLE, "NPROC")}
    proc = subprocess.run(
        [sys.executable, "-c", PROGRAM],
        cwd=REPO,
        env={**base, "JAX_PLATFORMS": "cpu", **env},
        capture_output=True,
        text=True,
        timeout=180,  # a deadlock sleeps for ever: this fails the test instead
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    return proc.stdout.strip().splitlines()[-1]


def test_two_batched_choleskys_at_once_finish_on_the_widened_pool():
    pool, variable = _run().split()[1:]
    assert int(pool) == int(variable) >= xla_cpu.MIN_THREADS


def test_a_pool_size_set_by_the_user_is_kept():
    assert _run(PJRT_NPROC="5").split()[1:] == ["5", "5"]
