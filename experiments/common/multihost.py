"""Several processes (multi-host training) start, refuse or go on together: ``jax.distributed.initialize`` from the
command line before any backend use, and one all-gather of each process's start-up outcome (``agree_or_raise``), so
that no process waits for one that has given up. With one process each is a no-op.

Start the same command on every host with ``distributed=true``; ``jax.distributed.initialize`` reads the coordinator,
process count and id from the cluster environment (SLURM, Open MPI, TPU pods) or from ``coordinator_address=host:port
num_processes=N process_id=i``. Envs are split over all devices of all hosts (``num_envs`` must be divisible by the
global device count). Process 0 claims (locks) and names the run dir, and every process follows its outcome (a
refusal in start-up is every process's one line); process 0 writes the logs, all write checkpoints.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from typing import Any, TypeVar

import jax
import ml_collections
import numpy as np
from jax.experimental import multihost_utils

from experiments.common import run_config as cfg_lib
from experiments.common.run_config import ConfigError

T = TypeVar("T")
AGREE_BYTES = 4096  # room for one process's outcome (JSON) in the multi-host exchange
KEYS = ("distributed", "coordinator_address", "num_processes", "process_id")


def maybe_init_distributed(pairs: list[tuple[str, str]]) -> None:
    """``jax.distributed.initialize`` must run before any backend use, so its keys are parsed ahead of the rest."""
    pre = cfg_lib.apply_overrides(cfg_lib.default_config("cpu"), [(k, v) for k, v in pairs if k in KEYS])
    if pre.distributed:
        try:
            jax.distributed.initialize(
                coordinator_address=pre.coordinator_address or None,
                num_processes=pre.num_processes if pre.num_processes > 0 else None,
                process_id=pre.process_id if pre.process_id >= 0 else None,
            )
        except (RuntimeError, ValueError) as e:  # no cluster found, a bad address, a backend started too early
            raise ConfigError(
                f"distributed=true: jax.distributed.initialize failed: {str(e).splitlines()[0]}"
            ) from None


def agree_across_processes(config: ml_collections.ConfigDict, error: str) -> str:
    """Multi-host: only process 0 claims the run dir and names it, so every process takes process 0's ``run_dir`` and
    ``resume`` (``claim`` may restart a run that never wrote a checkpoint) and the first error of any process. One
    process: ``error`` as it is."""
    if jax.process_count() == 1:
        return error
    mine: dict[str, Any] = {"error": error}
    if jax.process_index() == 0:
        mine.update(resume=bool(config.resume), run_dir=config.run_dir)
    encoded = json.dumps(mine).encode()
    if len(encoded) > AGREE_BYTES:  # a very long path or message: the refusal still reaches everyone
        encoded = json.dumps({"error": "start-up failed (a run_dir or message too long to share)"}).encode()
    row = np.zeros(AGREE_BYTES, np.uint8)
    row[: len(encoded)] = np.frombuffer(encoded, np.uint8)
    rows = np.asarray(multihost_utils.process_allgather(row))  # (process_count, AGREE_BYTES), in process order
    outcomes = [json.loads(bytes(r).rstrip(b"\0")) for r in rows]
    if "run_dir" in outcomes[0]:
        config.resume, config.run_dir = outcomes[0]["resume"], outcomes[0]["run_dir"]
    errors = [f"process {i}: {o['error']}" if i else o["error"] for i, o in enumerate(outcomes) if o["error"]]
    return errors[0] if errors else ""


def agree_or_raise(config: ml_collections.ConfigDict, failure: BaseException | None) -> None:
    """Raises this process's ``failure`` (bad input as ``ConfigError``, one line), or another process's refusal."""
    error = ""
    if isinstance(failure, ValueError):  # e.g. num_envs not divisible by the device count (ConfigError is one too)
        error = str(failure).splitlines()[0]
    elif isinstance(failure, OSError):
        error = (
            f"run_dir={config.run_dir!r} cannot be written ({failure.strerror}); allowed: a path in a folder you can "
            "write"
        )
    elif failure is not None:  # a bug or an interrupt: the others stop in one line, this process raises it as it is
        error = f"start-up failed ({type(failure).__name__})"
    error = agree_across_processes(config, error)
    if failure is not None and not isinstance(failure, (ValueError, OSError)):
        raise failure
    if error:
        raise ConfigError(error)


def together(config: ml_collections.ConfigDict, build: Callable[[], T], claim: Callable[[], Any]) -> tuple[T, Any]:
    """``build()`` on every process, then ``claim()`` on process 0 (the run dir's lock, or None elsewhere): each
    step's outcome shared before the next (``agree_or_raise``), so that every process refuses, or goes on, together;
    a lock taken before another process's refusal is released (its folder removed if it made it)."""
    built, lock, failure = None, None, None
    try:
        built = build()
    except BaseException as e:  # noqa: BLE001 -- shared first, so no process waits for one that has given up
        failure = e
    agree_or_raise(config, failure)
    try:
        lock = claim() if jax.process_index() == 0 else None
    except BaseException as e:  # noqa: BLE001
        failure = e
    try:
        agree_or_raise(config, failure)
    except BaseException:
        if lock is not None:
            lock.release(remove_empty_folder=True)
        raise
    return built, lock  # pyright: ignore[reportReturnType] -- built is set: agree_or_raise raised otherwise
