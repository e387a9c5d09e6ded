"""Rollout: ``lax.scan`` over ``unroll_length`` steps of B vmapped envs with the stochastic policy.

The env must be wrapped by ``envs.wrappers.wrap_for_training`` (episode bookkeeping, auto-reset that keeps
``info['terminal_obs']``). Action noise for env b at step t uses the key ``fold_in(fold_in(key_rollout, t), env_id_b)``
with a GLOBAL env id, so a trajectory does not depend on how envs are split across devices.
"""

from __future__ import annotations

from typing import cast

import jax
import jax.numpy as jnp
from brax.envs.base import Env, State
from flax import struct

from envs.wrappers import event_metrics
from ppo import networks as nets
from ppo import normalization


@struct.dataclass
class Transition:
    """Rollout data, leading shape [T, B].

    Attributes:
      obs: [T, B, D] raw observation s_t the action was taken in.
      action: [T, B, A] raw Gaussian sample u_t (the env received clip(u_t, -1, 1)).
      log_prob: [T, B] behaviour log pi_old(u_t | s_t).
      reward: [T, B] r_t.
      next_obs: [T, B, D] TRUE next observation s'_t (terminal obs where the episode ended).
      termination: [T, B] 1 where the episode terminated (no bootstrap).
      truncation: [T, B] 1 where the length cap ended it (bootstrap from next_obs).
    """

    obs: jax.Array
    action: jax.Array
    log_prob: jax.Array
    reward: jax.Array
    next_obs: jax.Array
    termination: jax.Array
    truncation: jax.Array


def episode_summary(state: State, count_metrics: tuple[str, ...] = ()) -> dict[str, jax.Array]:
    """Per-step episode-end sums, [B] -> scalars: ``episodes`` ended, and the sums over those episodes of
    ``return``, ``length``, of each metric's per-episode mean (``metric/<name>``) and, for the env's event metrics
    (``count_metrics``: per-step counts, ``envs.wrappers.event_metrics``), of its per-episode total
    (``count/<name>``: events per finished episode, summed over episodes) and of the indicator total > 0
    (``any/<name>``: finished episodes with at least one event); ``truncated``: those ended by the length cap."""
    done = state.done > 0
    totals = state.info["episode_metrics"]
    length = jnp.maximum(totals["length"], 1.0)
    at_end = lambda x: jnp.sum(jnp.where(done, x, 0.0))  # where: a running env's total never leaks in, NaN or not
    out = {
        "episodes": jnp.sum(done.astype(jnp.float32)),
        "return": at_end(totals["return"]),
        "length": at_end(totals["length"]),
        "truncated": at_end(state.info["truncation"]),  # ended by the length cap, not by a fall
    }
    for name, value in totals.items():
        if name not in ("return", "length"):
            out[f"metric/{name}"] = at_end(value / length)
        if name in count_metrics:
            out[f"count/{name}"] = at_end(value)
            out[f"any/{name}"] = at_end((value > 0).astype(jnp.float32))
    return out


def collect_rollout(
    env: Env,
    networks: nets.Networks,
    params: nets.AgentParams,
    normalizer: normalization.RunningStats,
    env_state: State,
    key_rollout: jax.Array,
    unroll_length: int,
    env_ids: jax.Array,
    obs_clip: float = 5.0,
) -> tuple[State, Transition, dict[str, jax.Array]]:
    """Runs the behaviour policy for ``unroll_length`` steps.

    Args:
      env: the training-wrapped env (batched).
      networks, params, normalizer: the behaviour policy.
      env_state: batched state [B, ...].
      key_rollout: key for this rollout's action noise.
      unroll_length: T.
      env_ids: [B] int32 global ids of these envs (noise keys).
      obs_clip: normalised-observation clip.

    Returns:
      (env state after T steps, Transition [T, B, ...], episode-end sums over the T steps (see ``episode_summary``)).
    """

    def step(state: State, t: jax.Array) -> tuple[State, tuple[Transition, dict[str, jax.Array]]]:
        key_t = jax.random.fold_in(key_rollout, t)
        keys_action = jax.vmap(lambda i: jax.random.fold_in(key_t, i))(env_ids)
        obs = cast(jax.Array, state.obs)  # brax's Observation also allows a dict; the training envs' is an array
        obs_norm = normalization.normalize(normalizer, obs, clip=obs_clip)
        mean, log_std = networks.policy.apply(params.policy, obs_norm)
        raw_action = jax.vmap(nets.sample_action)(keys_action, mean, log_std)
        log_prob = nets.gaussian_log_prob(raw_action, mean, log_std)
        nstate = env.step(state, nets.env_action(raw_action))
        truncation = nstate.info["truncation"]
        transition = Transition(
            obs=obs,
            action=raw_action,
            log_prob=log_prob,
            reward=nstate.reward,
            next_obs=nstate.info["terminal_obs"],
            termination=nstate.done * (1.0 - truncation),
            truncation=truncation,
        )
        return nstate, (transition, episode_summary(nstate, counts))

    counts = event_metrics(env)  # the env's own event metrics (a Python attribute, read once at trace time)
    env_state, (transitions, summaries) = jax.lax.scan(step, env_state, jnp.arange(unroll_length))
    return env_state, transitions, jax.tree.map(lambda x: jnp.sum(x, axis=0), summaries)
