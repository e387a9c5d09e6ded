"""Running observation statistics (Welford / Chan parallel update) shared between mirrored observation pairs.

The paper (Sec. III-B) shares the normalisation mean and std "among the two symmetric groups". Here every update uses
the batch {s} together with its mirror {f(s)}. For an involutive signed permutation f this makes the statistics
f-invariant, mean[perm] * sign == mean and std[perm] == std, hence

    normalize(f(s)) == f(normalize(s))                                   (bitwise, not just approximately)

The update is arranged so the invariance holds exactly in floating point: the batch sum of the mirrored set is
``S + f(S)`` (IEEE addition commutes, sign flips are exact) and its centred second moment ``Q + Q[perm]``, rather than
reductions over a concatenated array whose summation order would differ between mirrored components.

Rows with a non-finite entry are left out of the update (and counted by the caller), so one bad observation cannot
poison the statistics for the rest of training.
"""

from __future__ import annotations

from typing import Any

import jax
import jax.numpy as jnp
from flax import struct

from ppo.symmetry import MirrorMap


@struct.dataclass
class RunningStats:
    """Welford state over observations of size D.

    Attributes:
      count: () number of samples seen (float32; mirrored copies included).
      mean: (D,) running mean.
      m2: (D,) running sum of squared deviations from the mean (variance = m2 / count).
    """

    count: jax.Array
    mean: jax.Array
    m2: jax.Array


def init(obs_size: int) -> RunningStats:
    """Empty statistics: ``normalize`` is the identity (mean 0, std 1) until the first update."""
    return RunningStats(
        count=jnp.zeros((), jnp.float32),
        mean=jnp.zeros((obs_size,), jnp.float32),
        m2=jnp.zeros((obs_size,), jnp.float32),
    )


def update(
    stats: RunningStats,
    obs: jax.Array,
    mirror: MirrorMap | None = None,
    axis_name: str | None = None,
) -> tuple[RunningStats, jax.Array]:
    """Merges a batch into the statistics.

    Args:
      stats: current statistics.
      obs: [..., D] raw observations (any leading shape, e.g. [T, B, D]).
      mirror: if given, the batch is {obs} U {f(obs)} (shared statistics of the two symmetric groups).
      axis_name: a mapped axis (shard_map / pmap) to reduce the batch over, so all devices hold the same statistics.

    Returns:
      (new statistics, number of rows skipped for being non-finite, summed over ``axis_name``).
    """
    x = obs.reshape(-1, obs.shape[-1]).astype(jnp.float32)
    finite = jnp.all(jnp.isfinite(x), axis=-1)  # [N]
    w = finite.astype(jnp.float32)[:, None]
    x = jnp.where(w > 0, x, 0.0)
    n = jnp.sum(w[:, 0])
    s = jnp.sum(x, axis=0)
    skipped = jnp.sum(1.0 - w[:, 0])
    if axis_name is not None:
        n, s, skipped = jax.lax.psum((n, s, skipped), axis_name)
    if mirror is not None:
        n = 2.0 * n
        s = s + mirror(s)
    batch_mean = s / jnp.maximum(n, 1.0)
    q = jnp.sum(w * jnp.square(x - batch_mean), axis=0)
    if axis_name is not None:
        q = jax.lax.psum(q, axis_name)
    if mirror is not None:
        # second moment of f(x) about the f-invariant mean: component i is that of x[perm[i]]
        q = q + q[mirror.perm]
    total = stats.count + n
    safe_total = jnp.maximum(total, 1.0)
    delta = batch_mean - stats.mean
    mean = stats.mean + delta * (n / safe_total)
    m2 = stats.m2 + q + jnp.square(delta) * (stats.count * n / safe_total)
    return RunningStats(count=total, mean=mean, m2=m2), skipped


def std(stats: RunningStats, var_eps: float = 1e-6) -> jax.Array:
    """(D,) standard deviation sqrt(m2 / count + var_eps); 1 before any data."""
    var = stats.m2 / jnp.maximum(stats.count, 1.0)
    return jnp.where(stats.count > 0, jnp.sqrt(var + var_eps), 1.0)


def normalize(stats: RunningStats, obs: jax.Array, clip: float = 5.0, var_eps: float = 1e-6) -> jax.Array:
    """[..., D] -> [..., D]: (obs - mean) / std, clipped to [-clip, clip] (clip <= 0: no clipping)."""
    z = (obs - stats.mean) / std(stats, var_eps)
    if clip > 0:
        z = jnp.clip(z, -clip, clip)
    return z


def tree_all_finite(tree: Any) -> jax.Array:
    """() bool: every floating-point leaf of ``tree`` is finite (the NaN guard of an update, the checkpoint's check).
    Integer leaves (counters, keys as data) are always finite."""
    leaves = [jnp.all(jnp.isfinite(x)) for x in jax.tree.leaves(tree) if jnp.issubdtype(x.dtype, jnp.inexact)]
    return jnp.all(jnp.stack(leaves)) if leaves else jnp.array(True)
