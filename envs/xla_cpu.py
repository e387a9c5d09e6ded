"""XLA:CPU's intra-op thread pool, sized so that MJX's batched Cholesky factorisations cannot deadlock it.

jaxlib's LAPACK kernels (jaxlib 0.10, ``jaxlib/cpu/lapack_kernels.cc``: ``ParallelBatchMap``) split a batch of
factorisations over the CPU client's intra-op pool from inside one of its workers, then wait for the pieces. When as
many batched factorisations run at once as the pool has threads, every worker waits and no piece runs: the process
sleeps for ever at its next host read (docs/benchmarks.md, "Known problems"). MJX factors the mass matrix and its
Newton solver's Hessian by Cholesky; the pool has one thread per core, so two factorisations at once deadlock a
2-core machine. A pool of one runs each batch inline (no deadlock, but no parallel loops either); ``MIN_THREADS``
makes the pool larger than the factorisations seen running at once (two).
"""

from __future__ import annotations

import os

MIN_THREADS = 8
# read by XLA's CPU client when JAX first starts it (``xla/pjrt/cpu/cpu_client.cc``, ``DefaultThreadPoolSize``; NPROC
# is its older name); setting it later changes nothing
POOL_VARIABLES = ("PJRT_NPROC", "NPROC")


def widen_intra_op_pool() -> None:
    """Sets PJRT_NPROC to max(MIN_THREADS, the cores this process may use) unless the user has set either variable."""
    if any(name in os.environ for name in POOL_VARIABLES):
        return
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)
    os.environ[POOL_VARIABLES[0]] = str(max(MIN_THREADS, cores))
