"""XLA:CPU's intra-op thread pool, sized against a deadlock under MJX's batched Cholesky factorisations.

jaxlib's LAPACK kernels (jaxlib 0.10, ``jaxlib/cpu/lapack_kernels.cc``: ``ParallelBatchMap``) split a batch of
factorisations over the CPU client's intra-op pool from inside one of its workers, then wait for the pieces. When
every worker is in such a wait, no piece runs and the process sleeps for ever at its next host read; as many batched
factorisations at once as the pool has threads can do it (docs/benchmarks.md, "Known problems"). MJX factors the mass
matrix and its Newton solver's Hessian by Cholesky; the pool has one thread per core, so two factorisations at once
can deadlock a 2-core machine. A pool of one runs each batch inline (no deadlock, but no parallel loops either);
``MIN_THREADS`` makes the pool larger than the factorisations seen running at once (two); on 2 cores 4 threads stepped
L1 no slower than 2, 8 slower (docs/benchmarks.md).
"""

from __future__ import annotations

import os

MIN_THREADS = 4
# read by XLA's CPU client when JAX first starts it (``xla/pjrt/cpu/cpu_client.cc``, ``DefaultThreadPoolSize``, before
# NPROC, a CI system's core count, which is not taken as a choice of the pool); setting it later changes nothing
POOL_VARIABLE = "PJRT_NPROC"


def widen_intra_op_pool() -> None:
    """Sets PJRT_NPROC to max(MIN_THREADS, the cores this process may use) unless the user has set it."""
    if POOL_VARIABLE in os.environ:
        return
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)
    os.environ[POOL_VARIABLE] = str(max(MIN_THREADS, cores))
