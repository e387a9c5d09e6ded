"""PPO loss: clipped surrogate, value regression to the lambda-returns, entropy bonus.

    ratio_i  = exp(log pi_theta(A_i | S_i) - log pi_old(A_i | S_i))
    L_clip   = -mean_i min(ratio_i Ad_i, clip(ratio_i, 1 - eps, 1 + eps) Ad_i)
    L_value  = 0.5 * mean_i (V_theta(S_i) - G_i)^2
    L        = L_clip + vf_coef * L_value - ent_coef * mean_i H[pi_theta(. | S_i)]

Diagnostics: approx KL  = mean((ratio - 1) - log ratio)  (Schulman's unbiased, non-negative k3 estimator),
clip fraction = mean(|ratio - 1| > eps).
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp

from ppo import networks as nets
from ppo import normalization
from ppo.symmetry import Minibatch


class LossConfig(NamedTuple):
    clip_eps: float = 0.2
    vf_coef: float = 0.5
    ent_coef: float = 0.0
    obs_clip: float = 5.0


def clipped_surrogate(
    log_prob: jax.Array, old_log_prob: jax.Array, advantage: jax.Array, clip_eps: float
) -> tuple[jax.Array, dict[str, jax.Array]]:
    """L_clip over [M] samples; returns (loss, {'approx_kl', 'clip_frac'})."""
    log_ratio = log_prob - old_log_prob
    ratio = jnp.exp(log_ratio)
    unclipped = ratio * advantage
    clipped = jnp.clip(ratio, 1.0 - clip_eps, 1.0 + clip_eps) * advantage
    loss = -jnp.mean(jnp.minimum(unclipped, clipped))
    approx_kl = jnp.mean((ratio - 1.0) - log_ratio)
    clip_frac = jnp.mean((jnp.abs(ratio - 1.0) > clip_eps).astype(jnp.float32))
    return loss, {"approx_kl": jax.lax.stop_gradient(approx_kl), "clip_frac": clip_frac}


def value_loss(values: jax.Array, targets: jax.Array) -> jax.Array:
    """0.5 * mean (V - G)^2 over [M]."""
    return 0.5 * jnp.mean(jnp.square(values - targets))


def ppo_loss(
    params: nets.AgentParams,
    minibatch: Minibatch,
    networks: nets.Networks,
    normalizer: normalization.RunningStats,
    config: LossConfig,
) -> tuple[jax.Array, dict[str, jax.Array]]:
    """Total PPO loss on a (possibly augmented) minibatch of [M, ...] samples; returns (loss, metrics)."""
    obs = normalization.normalize(normalizer, minibatch.obs, clip=config.obs_clip)
    mean, log_std = networks.policy.apply(params.policy, obs)
    log_prob = nets.gaussian_log_prob(minibatch.action, mean, log_std)
    policy_loss, diag = clipped_surrogate(log_prob, minibatch.log_prob, minibatch.advantage, config.clip_eps)
    v_loss = value_loss(networks.value.apply(params.value, obs), minibatch.target_value)
    entropy = jnp.mean(nets.gaussian_entropy(log_std))
    total = policy_loss + config.vf_coef * v_loss - config.ent_coef * entropy
    metrics = {
        "loss": total,
        "policy_loss": policy_loss,
        "value_loss": v_loss,
        "entropy": entropy,
        **diag,
    }
    return total, metrics
