"""What the training step reports beside the losses: the policy's mirror symmetry on the rollout states (paper
Sec. V-C), the critic's explained variance, the policy std per action group."""

from __future__ import annotations

from typing import TYPE_CHECKING

import jax
import jax.numpy as jnp

from ppo import networks as nets
from ppo import normalization
from ppo import symmetry as sym_lib
from ppo.collectives import pmean, psum

if TYPE_CHECKING:
    from ppo.step import StepContext

Metrics = dict[str, jax.Array]


def symmetry_diagnostics(
    ctx: StepContext, params: nets.AgentParams, normalizer: normalization.RunningStats, obs: jax.Array
) -> Metrics:
    """How mirror-symmetric the policy is on the rollout states [..., D], with its mean actions (paper Sec. V-C):

    msi: mean MSI of the residuals; mirror_mse: mean over samples and action dims of delta^2 with
    delta = g(mu(S)) - mu(f(S)); delta_sigma_sq: mean over samples of sum_i (delta_i / sigma_i)^2 (how many standard
    deviations a mirrored sample lies off the policy: its importance weight decays like exp(-x / 2)).
    """
    sym = ctx.symmetry
    assert sym is not None  # called only with mirror maps (ppo.step)
    both = jnp.stack([obs, sym.obs(obs)])
    mean, log_std = ctx.networks.policy.apply(
        params.policy, normalization.normalize(normalizer, both, clip=ctx.config.obs_clip)
    )
    delta = sym.action(mean[0]) - mean[1]
    residuals, mirrored = sym_lib.mirrored_residuals(mean[0], mean[1], sym.action, ctx.residual_scale)
    out = {
        "msi": jnp.mean(sym_lib.mirror_symmetry_index(residuals, mirrored)),
        "mirror_mse": jnp.mean(jnp.square(delta)),
        "delta_sigma_sq": jnp.mean(jnp.sum(jnp.square(delta * jnp.exp(-log_std[1])), axis=-1)),
        "policy_std": jnp.mean(jnp.exp(log_std)),
    }
    return pmean(out, ctx.axis_name)


def explained_variance(values: jax.Array, returns: jax.Array, axis_name: str | None) -> jax.Array:
    """1 - Var(G - V) / Var(G) over all devices' samples [N] (1: the critic explains the returns; <= 0: no better
    than their mean)."""
    n = psum(jnp.asarray(values.size, jnp.float32), axis_name)
    mean = lambda x: psum(jnp.sum(x), axis_name) / n
    var = lambda x: mean(jnp.square(x - mean(x)))
    return 1.0 - var(returns - values) / jnp.maximum(var(returns), 1e-12)


def std_by_group(ctx: StepContext, params: nets.AgentParams, obs: jax.Array) -> Metrics:
    """Mean policy std of each action group of the env (``policy_std/<group>``; state-independent, so one obs
    [1, D] suffices)."""
    if not ctx.action_groups:
        return {}
    _, log_std = ctx.networks.policy.apply(params.policy, obs)
    std = jnp.exp(log_std[0])
    return {f"policy_std/{name}": jnp.mean(std[jnp.asarray(idx)]) for name, idx in ctx.action_groups.items()}
