"""Run Brax 0.14.2's PPO (our benchmark peer) on JAX >= 0.10.

Brax 0.14.2's ``ppo.train`` calls ``jax.device_put_replicated``, which JAX removed in 0.10 (it now raises
AttributeError). ``install()`` puts back the drop-in replacement given by JAX's pmap migration guide: stack copies
along a new leading axis and place them with a ``NamedSharding`` over the given devices. Nothing else is changed;
our own PPO does not need this.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np


def _sharding(devices):
    mesh = jax.sharding.Mesh(np.asarray(devices), ("devices",))
    return jax.sharding.NamedSharding(mesh, jax.sharding.PartitionSpec("devices"))


def device_put_replicated(x, devices):
    """``jax.device_put_replicated``: a copy of every leaf of ``x`` on each device, stacked on axis 0."""
    sharding = _sharding(devices)
    return jax.tree.map(lambda a: jax.device_put(jnp.stack([jnp.asarray(a)] * len(devices)), sharding), x)


def device_put_sharded(shards, devices):
    """``jax.device_put_sharded``: shard i of every leaf on device i, stacked on axis 0."""
    sharding = _sharding(devices)
    return jax.tree.map(lambda *xs: jax.device_put(jnp.stack([jnp.asarray(a) for a in xs]), sharding), *shards)


def install() -> None:
    """Define the two removed functions on the ``jax`` module where this JAX lacks them (idempotent)."""
    for name, fn in (("device_put_replicated", device_put_replicated), ("device_put_sharded", device_put_sharded)):
        try:
            getattr(jax, name)
        except AttributeError:
            setattr(jax, name, fn)
