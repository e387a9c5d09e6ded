"""Value-target normalisation with preserved outputs (PopArt: van Hasselt et al. 2016, "Learning values across many
orders of magnitude"), so that the critic's regression has targets of unit scale whatever the reward's scale.

The critic outputs a normalised value v; the value is V = sigma * v + mu. Each iteration

    mu'  = EMA of mean(G),   nu' = EMA of mean(G^2),   sigma' = sqrt(max(nu' - mu'^2, eps))   (debiased EMA, rate
                                                                                              ``RATE`` per iteration)
    W'   = W sigma / sigma',   b' = (sigma b + mu - mu') / sigma'       (the critic's last layer: V unchanged)

and the critic regresses v on (G - mu') / sigma'. Scaling every reward by c > 0 scales mu, sigma, V and G by c and
leaves the normalised targets, the (normalised) advantages and so every update unchanged (tested).
"""

from __future__ import annotations

from typing import Any

import jax
import jax.numpy as jnp
from flax import struct

RATE = 0.01  # weight of one iteration's batch in the EMA (memory about 100 iterations); debiased at the start
VAR_EPS = 1e-8


@struct.dataclass
class ValueStats:
    """Debiased EMA of the value targets: mean = m1 / weight, E[G^2] = m2 / weight (weight 0: no data yet)."""

    m1: jax.Array
    m2: jax.Array
    weight: jax.Array


def init() -> ValueStats:
    """Empty statistics: ``denormalize`` gives 0 and ``normalize`` is the identity until the first ``update``."""
    zero = jnp.zeros((), jnp.float32)
    return ValueStats(m1=zero, m2=zero, weight=zero)


def mean_std(stats: ValueStats) -> tuple[jax.Array, jax.Array]:
    """(mu, sigma) of the statistics; (0, 1) before any data."""
    w = jnp.maximum(stats.weight, 1e-12)
    mu = jnp.where(stats.weight > 0, stats.m1 / w, 0.0)
    var = jnp.where(stats.weight > 0, stats.m2 / w - jnp.square(mu), 1.0)
    return mu, jnp.sqrt(jnp.maximum(var, VAR_EPS))


def update(stats: ValueStats, targets: jax.Array, axis_name: str | None = None) -> ValueStats:
    """Merges a batch of targets [...] (all devices' when ``axis_name`` is given) into the EMA."""
    x = targets.astype(jnp.float32).reshape(-1)
    n, s1, s2 = jnp.asarray(x.size, jnp.float32), jnp.sum(x), jnp.sum(jnp.square(x))
    if axis_name is not None:
        n, s1, s2 = jax.lax.psum((n, s1, s2), axis_name)
    keep = 1.0 - RATE
    return ValueStats(
        m1=keep * stats.m1 + RATE * s1 / n, m2=keep * stats.m2 + RATE * s2 / n, weight=keep * stats.weight + RATE
    )


def preserve_outputs(value_params: Any, old: ValueStats, new: ValueStats) -> Any:
    """The critic's params with its last Dense layer rescaled so that sigma * v + mu is the same under ``new`` as
    under ``old`` (PopArt's "preserving outputs precisely"). The layer is the one named ``out`` (ppo.networks.MLP)."""
    mu, sigma = mean_std(old)
    mu_new, sigma_new = mean_std(new)
    # before any data there is no output to preserve (denormalize gives 0): the critic is left as initialised
    mu, sigma = jnp.where(old.weight > 0, mu, mu_new), jnp.where(old.weight > 0, sigma, sigma_new)

    found = []

    def rescale(tree):
        if isinstance(tree, dict) and "out" in tree and set(tree["out"]) == {"kernel", "bias"}:
            out = tree["out"]
            found.append(1)
            scaled = {
                "kernel": out["kernel"] * (sigma / sigma_new),
                "bias": (sigma * out["bias"] + mu - mu_new) / sigma_new,
            }
            return {**tree, "out": scaled}
        if isinstance(tree, dict):
            return {k: rescale(v) for k, v in tree.items()}
        return tree

    out = rescale(value_params)
    if len(found) != 1:
        raise ValueError(f"the critic has {len(found)} output layers named 'out'; PopArt needs exactly one")
    return out


def denormalize(stats: ValueStats, v: jax.Array) -> jax.Array:
    """V = sigma * v + mu; 0 before any data (the untrained critic's output has no scale yet, so the first
    iteration's advantages are the discounted rewards themselves, which keeps even it invariant to their scale)."""
    mu, sigma = mean_std(stats)
    return jnp.where(stats.weight > 0, sigma * v + mu, jnp.zeros_like(v))


def normalize(stats: ValueStats, g: jax.Array) -> jax.Array:
    """(G - mu) / sigma: the critic's regression target for the value targets ``g`` [...]."""
    mu, sigma = mean_std(stats)
    return (g - mu) / sigma
