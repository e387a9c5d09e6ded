"""The optimiser: gradient clipping (per network or global), Adam with its learning rate held in the optimiser
state, the linear schedule and rsl_rl's adaptive-KL rule (``lr_schedule``), a separate critic rate
(``value_learning_rate``)."""

from __future__ import annotations

from typing import Any, NamedTuple, cast

import jax
import jax.numpy as jnp
import optax

from ppo.config import ADAPTIVE_LR_BOUNDS, ADAPTIVE_LR_FACTOR, PPOConfig


def learning_rate_schedule(config: PPOConfig) -> optax.Schedule:
    """Linear from ``learning_rate`` to ``final_learning_rate`` over all updates of the run (then constant)."""
    linear = optax.linear_schedule(config.learning_rate, config.final_learning_rate, config.num_updates)
    lo, hi = sorted((config.learning_rate, config.final_learning_rate))
    return lambda count: jnp.clip(linear(count), lo, hi)  # no float round-off below the final value


def clip_by_part_norm(max_norm: float) -> optax.GradientTransformation:
    """Clips the actor's and the critic's gradients (``AgentParams.policy`` / ``.value``) each to global norm
    ``max_norm``. With one norm over both, the value gradients (returns of about 100 here) dominate it and the actor's
    step size varies with the critic's error."""
    clip = optax.clip_by_global_norm(max_norm)

    def update(updates, state, params=None):
        del params
        parts = {name: clip.update(getattr(updates, name), optax.EmptyState())[0] for name in ("policy", "value")}
        return updates.replace(**parts), state

    return optax.GradientTransformation(lambda params: optax.EmptyState(), update)


class PartState(NamedTuple):
    """The optimiser state of ``by_part``: the actor's and the critic's own."""

    policy: optax.OptState
    value: optax.OptState


def by_part(policy: optax.GradientTransformation, value: optax.GradientTransformation) -> optax.GradientTransformation:
    """``policy`` on the actor's updates (``AgentParams.policy``), ``value`` on the critic's; each has its own state."""

    def init(params):
        return PartState(policy.init(params.policy), value.init(params.value))

    def update(updates, state, params=None):
        p, sp = policy.update(updates.policy, state.policy, None if params is None else params.policy)
        v, sv = value.update(updates.value, state.value, None if params is None else params.value)
        return updates.replace(policy=p, value=v), PartState(sp, sv)

    return optax.GradientTransformation(init, update)


def make_optimizer(config: PPOConfig) -> optax.GradientTransformation:
    """Gradient-norm clipping (per network, or one global norm) then Adam, its learning rate a hyper-parameter held in
    the optimiser state (``current_learning_rate``): the linear schedule's value, or the adaptive rule's. With
    ``value_learning_rate`` > 0 the critic has its own Adam at that constant rate (``by_part``); otherwise the rate the
    adaptive rule sets for the policy's KL is also the critic's (docs/ablations.md, arm J)."""
    clip = (
        clip_by_part_norm(config.max_grad_norm)
        if config.separate_grad_clip
        else optax.clip_by_global_norm(config.max_grad_norm)
    )
    lr = learning_rate_schedule(config) if config.lr_schedule == "linear" else config.learning_rate
    adam = optax.inject_hyperparams(optax.adam, static_args=("eps",))
    if config.value_learning_rate:
        value = optax.adam(config.value_learning_rate, eps=config.adam_eps)
        return optax.chain(clip, by_part(adam(learning_rate=lr, eps=config.adam_eps), value))
    return optax.chain(clip, adam(learning_rate=lr, eps=config.adam_eps))


def _policy_adam(opt_state: optax.OptState) -> Any:
    adam = cast(tuple[Any, ...], opt_state)[1]  # optax.chain's state: (the clip's, Adam's or by_part's)
    return adam.policy if isinstance(adam, PartState) else adam


def current_learning_rate(opt_state: optax.OptState) -> jax.Array:
    """The policy's learning rate of the last Adam step (the initial one before any), from ``make_optimizer``'s
    state."""
    return _policy_adam(opt_state).hyperparams["learning_rate"]


def with_learning_rate(opt_state: optax.OptState, lr: jax.Array) -> optax.OptState:
    """``opt_state`` with the policy's learning rate of the next Adam step set to ``lr`` (lr_schedule=adaptive)."""
    adam = _policy_adam(opt_state)
    adam = adam._replace(hyperparams={**adam.hyperparams, "learning_rate": jnp.asarray(lr)})
    chain = cast(tuple[Any, ...], opt_state)  # optax.chain's state: (the clip's, Adam's or by_part's)
    if isinstance(chain[1], PartState):
        adam = chain[1]._replace(policy=adam)
    return (chain[0], adam)


def adaptive_learning_rate(lr: jax.Array, kl: jax.Array, desired_kl: float) -> jax.Array:
    """rsl_rl's adaptive-KL rule (rsl_rl/algorithms/ppo.py): lr / 1.5 when kl > 2 desired_kl, lr * 1.5 when
    0 < kl < desired_kl / 2, else unchanged; kept within ``ADAPTIVE_LR_BOUNDS``."""
    lo, hi = ADAPTIVE_LR_BOUNDS
    down = jnp.maximum(lo, lr / ADAPTIVE_LR_FACTOR)
    up = jnp.minimum(hi, lr * ADAPTIVE_LR_FACTOR)
    return jnp.where(kl > 2.0 * desired_kl, down, jnp.where((kl < 0.5 * desired_kl) & (kl > 0.0), up, lr))
