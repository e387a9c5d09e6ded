"""Start-up checks of a training run that need the built trainer but nothing allocated: its memory."""

from __future__ import annotations

from pathlib import Path
from typing import cast

import jax
import numpy as np

from experiments.common.run_config import ConfigError


def check_memory(trainer) -> None:
    """Refuses (ConfigError) a run whose state cannot fit: the env and training state (shapes from
    ``Trainer.abstract_state``, nothing allocated) held about three times (the state, the next state and the donated
    copy) plus one rollout's samples, against the memory the backend has (CPU: MemAvailable; GPU: the devices'
    limits). A lower bound: a run that passes may still need more (the solver's temporaries)."""
    leaves = jax.tree.leaves(trainer.abstract_state())
    state_bytes = sum(int(np.prod(x.shape)) * x.dtype.itemsize for x in leaves)
    cfg = trainer.config
    sample_floats = 2 * trainer.obs_size + trainer.action_size + 5  # obs, next obs, action, log-prob, reward, flags
    rollout_bytes = cfg.steps_per_iteration * cfg.num_seeds * sample_floats * 4
    need = 3 * state_bytes + rollout_bytes
    have = available_memory()
    if have is not None and need > have:
        raise ConfigError(
            f"num_envs={cfg.num_envs} (x num_seeds={cfg.num_seeds}) needs at least {need / 2**30:.1f} GiB "
            f"for its state and one rollout; this machine has {have / 2**30:.1f} GiB available; allowed: "
            f"num_envs up to about {int(cfg.num_envs * have / need)}"
        )


def available_memory() -> int | None:
    """Bytes the backend can use: the accelerators' limits summed, or MemAvailable on CPU (None: unknown)."""
    if jax.default_backend() != "cpu":
        stats = [d.memory_stats() or {} for d in jax.local_devices()]
        limits = [s.get("bytes_limit") for s in stats]
        return None if None in limits else int(sum(cast(list[int], limits)))  # (no None: checked)
    try:
        for line in Path("/proc/meminfo").read_text().splitlines():
            if line.startswith("MemAvailable:"):
                return int(line.split()[1]) * 1024
    except OSError:
        pass
    return None
