"""Deterministic-policy evaluation: each of ``num_envs`` envs plays one episode of at most ``episode_length`` steps.

The action is ``clip(mean(normalize(s)), -1, 1)`` (``ppo.networks``). The paper (Sec. V-A) reports the mean episode
duration of the deterministic policy over 1000 episodes; ``evaluate_episodes`` runs as many rounds of ``num_envs``
parallel episodes as needed, with one compiled function.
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


def make_evaluator(
    env: Env, networks: nets.Networks, episode_length: int, num_envs: int, obs_clip: float = 5.0
) -> Callable[[dict, normalization.RunningStats, jax.Array], dict[str, jax.Array]]:
    """Returns jitted ``evaluate(policy_params, normalizer, key) -> {'length', 'return', 'metric/<name>'}`` ([num_envs]
    each: episode length in steps, undiscounted return, per-step mean of each env metric over the episode)."""
    eval_env = wrap_for_eval(env, episode_length)

    def evaluate(policy_params: dict, normalizer: normalization.RunningStats, key: jax.Array) -> dict[str, jax.Array]:
        state = eval_env.reset(jax.random.split(key, num_envs))
        zeros = jnp.zeros((num_envs,), jnp.float32)
        sums0 = {name: zeros for name in state.metrics}

        def step(carry, _):
            state, alive, length, ret, sums = carry
            mean, _ = networks.policy.apply(policy_params, normalization.normalize(normalizer, state.obs, obs_clip))
            nstate = eval_env.step(state, nets.env_action(mean))
            live = alive > 0  # where, not a product: a finished env may keep stepping into NaN
            length = length + alive
            ret = jnp.where(live, ret + nstate.reward, ret)
            sums = {k: jnp.where(live, sums[k] + nstate.metrics[k], sums[k]) for k in sums}
            alive = alive * (1.0 - nstate.done)
            return (nstate, alive, length, ret, sums), None

        carry = (state, jnp.ones((num_envs,), jnp.float32), zeros, zeros, sums0)
        (_, _, length, ret, sums), _ = jax.lax.scan(step, carry, None, length=episode_length)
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
