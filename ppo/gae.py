"""Generalised advantage estimation with termination and truncation kept apart.

For a step t of env b (all arrays [T, B], float32):

    delta_t = r_t + gamma * (1 - term_t) * V(s'_t) - V(s_t)
    A_t     = delta_t + gamma * lambda * (1 - done_t) * A_{t+1},      A_T = 0,   done_t = max(term_t, trunc_t)
    G_t     = A_t + V(s_t)                                             (the lambda-return, the value target)

where s'_t is the TRUE next state of the transition (``info['terminal_obs']``: the state reached, not the reset state
that auto-reset puts in its place). A termination does not bootstrap (the value of a terminal state is 0); a
truncation (time limit) bootstraps from V(s'_t), and both cut the recursion because s_{t+1} belongs to a new episode.
Within an unroll the last step bootstraps from V(s'_{T-1}) in the same way, so no separate bootstrap value is needed.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp


def compute_gae(
    rewards: jax.Array,
    values: jax.Array,
    next_values: jax.Array,
    terminations: jax.Array,
    truncations: jax.Array,
    discount: float,
    gae_lambda: float,
) -> tuple[jax.Array, jax.Array]:
    """GAE(gamma, lambda) advantages and lambda-returns.

    Args:
      rewards: [T, B] r_t.
      values: [T, B] V(s_t) under the behaviour critic.
      next_values: [T, B] V(s'_t) of the true next state (terminal obs where the episode ended).
      terminations: [T, B] 1 where the episode terminated at step t (no bootstrap).
      truncations: [T, B] 1 where the time limit ended a non-terminated episode at step t (bootstrap).
      discount: gamma.
      gae_lambda: lambda.

    Returns:
      (advantages [T, B], lambda-returns [T, B]), with stopped gradients.
    """
    chex_shape = rewards.shape
    for name, x in (
        ("values", values),
        ("next_values", next_values),
        ("terminations", terminations),
        ("truncations", truncations),
    ):
        if x.shape != chex_shape:
            raise ValueError(f"{name} has shape {x.shape}, rewards {chex_shape}")
    not_term = 1.0 - terminations
    not_done = 1.0 - jnp.maximum(terminations, truncations)
    deltas = rewards + discount * not_term * next_values - values

    def backward(adv_next: jax.Array, xs: tuple[jax.Array, jax.Array]) -> tuple[jax.Array, jax.Array]:
        delta_t, not_done_t = xs
        adv_t = delta_t + discount * gae_lambda * not_done_t * adv_next
        return adv_t, adv_t

    _, advantages = jax.lax.scan(backward, jnp.zeros_like(rewards[0]), (deltas, not_done), reverse=True)
    returns = advantages + values
    return jax.lax.stop_gradient(advantages), jax.lax.stop_gradient(returns)
