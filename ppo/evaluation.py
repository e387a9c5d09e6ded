"""Policy evaluation: each of ``num_envs`` envs plays one episode of at most ``episode_length`` steps.

The deterministic policy acts with ``clip(mean(normalize(s)), -1, 1)`` (``ppo.networks``), the stochastic one with a
sample of the Gaussian. The paper (Sec. V-A) reports the mean episode duration of the deterministic policy over 1000
episodes; ``evaluate_episodes`` runs as many rounds of ``num_envs`` parallel episodes as needed, with one compiled
function.

With the env's mirror maps, every step also gives the paper's MSI (eq. MSI, Sec. V-C; ``ppo.symmetry``), averaged over
each trajectory: ``msi_deterministic`` compares the mean residuals at S_t with the mean residuals at f(S_t) mapped
back; ``msi_stochastic`` does the same with actions sampled from the stochastic policy at S_t and at f(S_t)
(independent samples), as the paper's text defines it. Both are computed on the states of the episode being played
(deterministic or stochastic, ``stochastic``).
"""

from __future__ import annotations

import math
from typing import Callable

import jax
import jax.numpy as jnp
import numpy as np
from brax.envs.base import Env

from envs.wrappers import wrap_for_eval
from ppo import networks as nets
from ppo import normalization
from ppo import symmetry as sym_lib


def make_evaluator(
    env: Env, networks: nets.Networks, episode_length: int, num_envs: int, obs_clip: float = 5.0,
    stochastic: bool = False,
) -> Callable[[dict, normalization.RunningStats, jax.Array], dict[str, jax.Array]]:
    """Returns jitted ``evaluate(policy_params, normalizer, key) -> {'length', 'return', 'metric/<name>'}`` ([num_envs]
    each: episode length in steps, undiscounted return, per-step mean of each env metric over the episode; with mirror
    maps also 'metric/msi_deterministic' and 'metric/msi_stochastic')."""
    eval_env = wrap_for_eval(env, episode_length)
    symmetry = sym_lib.symmetry_from_env(env)
    scale = sym_lib.residual_scale_of(env)

    def policy_step(policy_params, normalizer, obs, key):
        """(applied action [B, A], {msi_*: [B]}) at observations [B, D]."""
        both = obs[None] if symmetry is None else jnp.stack([obs, symmetry.obs(obs)])
        mean, log_std = networks.policy.apply(policy_params, normalization.normalize(normalizer, both, obs_clip))
        sample = nets.sample_action(key, mean, log_std)
        extra = {}
        if symmetry is not None:
            for name, act in (("msi_deterministic", mean), ("msi_stochastic", sample)):
                d, d_m = sym_lib.mirrored_residuals(act[0], act[1], symmetry.action, scale)
                extra[name] = sym_lib.mirror_symmetry_index(d, d_m)
        return nets.env_action(sample[0] if stochastic else mean[0]), extra

    def evaluate(policy_params: dict, normalizer: normalization.RunningStats, key: jax.Array) -> dict[str, jax.Array]:
        key_reset, key_act = jax.random.split(key)
        state = eval_env.reset(jax.random.split(key_reset, num_envs))
        zeros = jnp.zeros((num_envs,), jnp.float32)
        _, extra0 = policy_step(policy_params, normalizer, state.obs, key_act)
        sums0 = {name: zeros for name in (*state.metrics, *extra0)}

        def step(carry, t):
            state, alive, length, ret, sums = carry
            action, extra = policy_step(policy_params, normalizer, state.obs, jax.random.fold_in(key_act, t))
            nstate = eval_env.step(state, action)
            live = alive > 0  # where, not a product: a finished env may keep stepping into NaN
            length = length + alive
            ret = jnp.where(live, ret + nstate.reward, ret)
            values = {**nstate.metrics, **extra}
            sums = {k: jnp.where(live, sums[k] + values[k], sums[k]) for k in sums}
            alive = alive * (1.0 - nstate.done)
            return (nstate, alive, length, ret, sums), None

        carry = (state, jnp.ones((num_envs,), jnp.float32), zeros, zeros, sums0)
        (_, _, length, ret, sums), _ = jax.lax.scan(step, carry, jnp.arange(episode_length))
        out = {"length": length, "return": ret}
        out.update({f"metric/{k}": v / jnp.maximum(length, 1.0) for k, v in sums.items()})
        return out

    return jax.jit(evaluate)


def evaluate_episodes(
    evaluator: Callable, policy_params: dict, normalizer: normalization.RunningStats, num_episodes: int,
    num_envs: int, seed: int = 0,
) -> dict[str, np.ndarray]:
    """Runs ``ceil(num_episodes / num_envs)`` rounds; returns per-episode arrays [num_episodes]."""
    rounds = math.ceil(num_episodes / num_envs)
    key_eval = jax.random.PRNGKey(seed)
    results = [jax.device_get(evaluator(policy_params, normalizer, jax.random.fold_in(key_eval, r)))
               for r in range(rounds)]
    return {k: np.concatenate([r[k] for r in results])[:num_episodes] for k in results[0]}
