"""The cross-device reductions of the training step: ``jax.lax.psum`` / ``pmean`` over the mesh axis, or the value
itself on one device (``axis_name`` None: no collective at all, see ``ppo.trainer.Trainer``)."""

from __future__ import annotations

from typing import Any

import jax
import jax.numpy as jnp


def psum(x: Any, axis_name: str | None) -> Any:
    return x if axis_name is None else jax.lax.psum(x, axis_name)


def pmean(x: Any, axis_name: str | None) -> Any:
    return x if axis_name is None else jax.lax.pmean(x, axis_name)


def device_index(axis_name: str | None) -> jax.Array:
    return jnp.zeros((), jnp.int32) if axis_name is None else jax.lax.axis_index(axis_name)


def local_env_ids(num_local_envs: int, axis_name: str | None) -> jax.Array:
    """[B_local] global ids of this device's envs."""
    return device_index(axis_name) * num_local_envs + jnp.arange(num_local_envs, dtype=jnp.int32)
