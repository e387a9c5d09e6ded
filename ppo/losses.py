"""PPO loss: clipped surrogate, value regression to the lambda-returns, entropy bonus.

    ratio_i  = exp(log pi_theta(A_i | S_i) - log pi_old(A_i | S_i))      (log-ratio clamped to +-LOG_RATIO_MAX)
    s_i      = min(ratio_i Ad_i, clip(ratio_i, 1 - eps, 1 + eps) Ad_i)
    s_i      = max(s_i, c Ad_i)  where Ad_i < 0                            (dual clip, c = ``dual_clip`` > 1; 0: off)
    L_clip   = -mean_i w_i s_i          (w_i: 1, or a mirrored sample's truncated importance weight, ppo.symmetry)
    L_value  = 0.5 * mean_i (V_theta(S_i) - G_i)^2
    L_mirror = mean_{i < k} ||mu_theta(f(S_i)) - g(sg mu_theta(S_i))||^2   (the k mirrored samples; ``mirror_loss``)
    L        = L_clip + vf_coef * L_value - ent_coef * mean_i H[pi_theta(. | S_i)] + mirror_loss_coef * L_mirror

Diagnostics: approx KL  = mean((ratio - 1) - log ratio)  (Schulman's unbiased, non-negative k3 estimator),
clip fraction = mean(|ratio - 1| > eps), both over the ORIGINAL samples only (they measure the policy step); over the
mirrored samples alone they are ``*_mirrored`` when the minibatch is augmented. Gradient fraction ``grad_frac``: the
fraction of samples whose surrogate term still depends on the parameters (``carries_gradient``): a sample outside the
clip range on the side its advantage pushes to, past the dual clip, or at the log-ratio clamp contributes nothing to
the policy's gradient, whatever ``clip_frac`` says (a ratio below 1 - eps with Ad > 0 is "clipped" and still pulls).
Gradient weight ``grad_weight``: the mean of w_i r_i over the samples that carry gradient (0 elsewhere), the factor
by which a sample's d log pi / d theta enters the loss's gradient (times Ad_i): about ``grad_frac`` for on-policy
samples (r near 1), near 0 for mirrored samples far off the policy (r = e^-20 carries gradient in name only).

Why the dual clip (Ye et al. 2020, "Mastering Complex Control in MOBA Games with Deep RL", c = 3): the plain clipped
objective is unbounded for a negative advantage once the ratio exceeds 1 + eps (the min then picks ratio * Ad). The
mirrored samples of the symmetric augmentation make this bite: a mirrored pair (f(S), g(A)) is in general far from
the behaviour policy's mean (until the policy is symmetric), so its log-probability is very sensitive to the
parameters and its ratio can leave [1 - eps, 1 + eps] by orders of magnitude within one epoch; the dual clip caps
such a sample's term at c Ad, with no gradient (docs/ablations.md, "PPO stability with mirrored samples").
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp

from ppo import networks as nets
from ppo import normalization
from ppo.symmetry import MirrorMap, Samples

LOG_RATIO_MAX = 20.0  # |log ratio| beyond this is clamped (no gradient): exp stays finite, so no inf * 0 = NaN


class LossConfig(NamedTuple):
    """The loss's coefficients, by ``ppo.config.PPOConfig`` field name (``ppo.step.loss_config`` fills them)."""

    clip_eps: float
    vf_coef: float
    ent_coef: float
    obs_clip: float
    dual_clip: float
    mirror_loss_coef: float


def carries_gradient(log_ratio: jax.Array, advantage: jax.Array, clip_eps: float, dual_clip: float = 0.0) -> jax.Array:
    """[M] bool: whether sample i's term of ``clipped_surrogate`` has a non-zero gradient in its log-prob.

    min(r Ad, clip(r, 1 - eps, 1 + eps) Ad) follows r where r <= 1 + eps for Ad >= 0 and r >= 1 - eps for Ad < 0; the
    dual clip (c > 1) replaces it by the constant c Ad where Ad < 0 and r > c; |log r| at ``LOG_RATIO_MAX`` is clamped.
    """
    ratio = jnp.exp(log_ratio)
    follows = jnp.where(advantage >= 0.0, ratio <= 1.0 + clip_eps, ratio >= 1.0 - clip_eps)
    if dual_clip:
        follows = follows & ((advantage >= 0.0) | (ratio <= dual_clip))
    return follows & (jnp.abs(log_ratio) < LOG_RATIO_MAX)


def clipped_surrogate(
    log_prob: jax.Array,
    old_log_prob: jax.Array,
    advantage: jax.Array,
    clip_eps: float,
    dual_clip: float = 0.0,
    num_original: int | None = None,
    weight: jax.Array | None = None,
) -> tuple[jax.Array, dict[str, jax.Array]]:
    """L_clip over [M] samples (dual-clipped when ``dual_clip`` > 1); returns (loss, diagnostics).

    Diagnostics: 'approx_kl', 'clip_frac' over the first ``num_original`` samples (all when None); with
    ``num_original`` = n < M (samples n: are mirrored copies) also
    'approx_kl_mirrored', 'clip_frac_mirrored', 'grad_frac_mirrored', 'grad_weight_mirrored' (and 'weight_mirrored',
    their mean weight) over those. 'grad_frac': the fraction whose term carries gradient (``carries_gradient``),
    'grad_weight' the mean of w r over those (module docstring).
    ``weight``: [M] per-sample weights of the surrogate (None: all 1).
    """
    if dual_clip and dual_clip <= 1.0:
        raise ValueError(f"dual_clip must be 0 (off) or > 1, got {dual_clip}")
    raw_log_ratio = log_prob - old_log_prob
    log_ratio = jnp.clip(raw_log_ratio, -LOG_RATIO_MAX, LOG_RATIO_MAX)
    ratio = jnp.exp(log_ratio)
    unclipped = ratio * advantage
    clipped = jnp.clip(ratio, 1.0 - clip_eps, 1.0 + clip_eps) * advantage
    surrogate = jnp.minimum(unclipped, clipped)
    if dual_clip:
        surrogate = jnp.where(advantage < 0.0, jnp.maximum(surrogate, dual_clip * advantage), surrogate)
    loss = -jnp.mean(surrogate if weight is None else weight * surrogate)
    kl = jax.lax.stop_gradient((ratio - 1.0) - log_ratio)
    outside = (jnp.abs(ratio - 1.0) > clip_eps).astype(jnp.float32)
    active = jax.lax.stop_gradient(carries_gradient(raw_log_ratio, advantage, clip_eps, dual_clip)).astype(jnp.float32)
    pull = jax.lax.stop_gradient(active * ratio * (1.0 if weight is None else weight))
    n = log_prob.shape[0] if num_original is None else num_original
    diag = {
        "approx_kl": jnp.mean(kl[:n]),
        "clip_frac": jnp.mean(outside[:n]),
        "grad_frac": jnp.mean(active[:n]),
        "grad_weight": jnp.mean(pull[:n]),
    }
    if num_original is not None and num_original < log_prob.shape[0]:
        diag["approx_kl_mirrored"] = jnp.mean(kl[num_original:])
        diag["clip_frac_mirrored"] = jnp.mean(outside[num_original:])
        diag["grad_frac_mirrored"] = jnp.mean(active[num_original:])
        diag["grad_weight_mirrored"] = jnp.mean(pull[num_original:])
        if weight is not None:
            diag["weight_mirrored"] = jnp.mean(weight[num_original:])
    return loss, diag


def value_loss(values: jax.Array, targets: jax.Array) -> jax.Array:
    """0.5 * mean (V - G)^2 over [M]."""
    return 0.5 * jnp.mean(jnp.square(values - targets))


def mirror_loss(mean: jax.Array, num_original: int, action_mirror: MirrorMap) -> jax.Array:
    """Mirror loss of Yu et al. 2018 ("Learning Symmetric and Low-Energy Locomotion"; rsl_rl ``use_mirror_loss``).

    ``mean``: [n + k, A] policy means over an augmented minibatch whose rows n: are the mirrors f(S_i) of rows :k.
    Returns mean_{i < k} ||mu(f(S_i)) - g(stop_gradient(mu(S_i)))||^2: 0 for a mirror-symmetric policy; the gradient
    flows through the mirrored rows only (the target is held fixed). It grows with sym_ratio through k.
    """
    k = mean.shape[0] - num_original
    target = action_mirror(jax.lax.stop_gradient(mean[:k]))
    return jnp.mean(jnp.sum(jnp.square(mean[num_original:] - target), axis=-1))


def ppo_loss(
    params: nets.AgentParams,
    minibatch: Samples,
    networks: nets.Networks,
    normalizer: normalization.RunningStats,
    config: LossConfig,
    num_original: int | None = None,
    action_mirror: MirrorMap | None = None,
) -> tuple[jax.Array, dict[str, jax.Array]]:
    """Total PPO loss on a (possibly augmented) minibatch of [M, ...] samples; returns (loss, metrics).

    ``num_original``: how many leading samples are original (the rest mirrored copies of the first ones), for the
    diagnostics and the mirror loss (which also needs ``action_mirror``, g).
    """
    obs = normalization.normalize(normalizer, minibatch.obs, clip=config.obs_clip)
    mean, log_std = networks.policy.apply(params.policy, obs)
    log_prob = nets.gaussian_log_prob(minibatch.action, mean, log_std)
    policy_loss, diag = clipped_surrogate(
        log_prob,
        minibatch.log_prob,
        minibatch.advantage,
        config.clip_eps,
        config.dual_clip,
        num_original,
        minibatch.weight,
    )
    v_loss = value_loss(networks.value.apply(params.value, obs), minibatch.target_value)
    entropy = jnp.mean(nets.gaussian_entropy(log_std))
    total = policy_loss + config.vf_coef * v_loss - config.ent_coef * entropy
    extra = {}
    if num_original is not None and num_original < minibatch.size and action_mirror is not None:
        m_loss = mirror_loss(mean, num_original, action_mirror)
        extra["mirror_loss"] = m_loss
        if config.mirror_loss_coef > 0.0:
            total = total + config.mirror_loss_coef * m_loss
    metrics = {
        "loss": total,
        "policy_loss": policy_loss,
        "value_loss": v_loss,
        "entropy": entropy,
        **diag,
        **extra,
    }
    return total, metrics
