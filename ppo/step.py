"""PPO with symmetric partial data augmentation: the training state and the pure training step.

One training iteration (``training_step``) is

    rollout (T = unroll_length steps of B envs, behaviour params theta_old and normaliser N_old)
    -> V(s_t), V(s'_t) with theta_old -> GAE advantages and lambda-returns            (ppo.gae)
    -> advantages normalised over the whole (global) batch
    -> num_epochs x [shuffle, split into num_minibatches, each minibatch augmented with round(sym_ratio * M) mirrored
       samples (ppo.symmetry), Adam step on the PPO loss (ppo.losses)]
    -> observation statistics updated with {s} U {f(s)} of this rollout               (ppo.normalization)

The normaliser is updated AFTER the epochs, so the SGD sees the observations exactly as the behaviour policy did and
the first PPO ratio of every original sample is 1 (updating before, as Brax does, makes the stored behaviour log-probs
refer to a different input normalisation than the one being optimised).

Data parallelism: everything runs under one ``jax.shard_map`` over a 1-D mesh ``('data',)`` of all devices (all
hosts' devices after ``jax.distributed.initialize``). Envs are split across devices (env state sharded on its leading
axis); params, optimiser state, normaliser and RNG are replicated; gradients, loss metrics, advantage and observation
statistics are reduced with ``pmean`` / ``psum``, so every device applies the same update. Several iterations run
per host call (``lax.scan``) inside one jitted function with donated buffers and no host sync.

NaN guard: an update whose (device-averaged) loss or gradient is non-finite is skipped (params and optimiser state
kept) and counted in ``TrainingState.nan_skips`` and the metrics.

The settings and their defaults are ``ppo.config.PPOConfig``; ``ppo.trainer`` builds, shards and jits the step.

Several seeds (``num_seeds`` = K > 1): every state array gets a leading seed axis and the training step is vmapped
over it inside the same jitted chunk; seed i starts from ``PRNGKey(seed + i)``, so it reproduces the one-seed run of
that seed (tested to float32 round-off).
"""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Callable

import jax
import jax.numpy as jnp
import numpy as np
import optax
from brax.envs.base import Env, State
from flax import struct

from ppo import gae as gae_lib
from ppo import losses, normalization, value_norm
from ppo import networks as nets
from ppo import rollout as rollout_lib
from ppo import symmetry as sym_lib
from ppo.collectives import device_index, pmean, psum
from ppo.config import PPOConfig
from ppo.diagnostics import explained_variance, std_by_group, symmetry_diagnostics
from ppo.optimizer import adaptive_learning_rate, current_learning_rate, with_learning_rate

AXIS = "data"  # the mesh axis envs are split over
# shard_map's varying-axis type check is off: MJX's solver (lax.cond inside a scan) does not type-check under it.
# Replication of the P() outputs is by construction (every cross-device quantity goes through pmean / psum) and is
# tested against a one-device run (tests/ppo/test_ppo_train.py::test_two_devices_match_one_device).
CHECK_VMA = False
Metrics = dict[str, jax.Array]


@struct.dataclass
class TrainingState:
    """Everything that evolves during training except the env state (replicated across devices).

    Attributes:
      params: actor and critic params.
      opt_state: optax state.
      normalizer: shared-mirror running observation statistics.
      rng: (2,) uint32 key that seeds the next iteration (split into key_rollout, key_sgd, next).
      env_steps: () int32 env steps so far (all devices).
      iteration: () int32 training iterations so far.
      num_updates: () int32 Adam steps applied.
      nan_skips: () int32 updates skipped by the NaN guard so far.
      value_stats: the value targets' statistics (ppo.value_norm; unused unless ``normalize_value``).
    """

    params: nets.AgentParams
    opt_state: optax.OptState
    normalizer: normalization.RunningStats
    rng: jax.Array
    env_steps: jax.Array
    iteration: jax.Array
    num_updates: jax.Array
    nan_skips: jax.Array
    value_stats: value_norm.ValueStats


@dataclasses.dataclass(frozen=True)
class StepContext:
    """Static pieces of a training step (closed over, never traced)."""

    env: Env  # training-wrapped (batched) env
    networks: nets.Networks
    optimizer: optax.GradientTransformation
    config: PPOConfig
    symmetry: sym_lib.Symmetry | None
    num_local_envs: int
    num_devices: int = 1
    axis_name: str | None = AXIS
    residual_scale: np.ndarray | None = None  # (J,) residual saturations for the MSI (ppo.symmetry)
    action_groups: dict[str, np.ndarray] = dataclasses.field(default_factory=dict)  # for the per-group std log

    @property
    def local_minibatch_size(self) -> int:
        return self.config.unroll_length * self.num_local_envs // self.config.num_minibatches

    @property
    def num_mirrored(self) -> int:
        if self.symmetry is None:
            return 0
        return sym_lib.num_mirrored(self.local_minibatch_size, self.config.sym_ratio)


def local_env_ids(num_local_envs: int, axis_name: str | None) -> jax.Array:
    """[B_local] global ids of this device's envs."""
    return device_index(axis_name) * num_local_envs + jnp.arange(num_local_envs, dtype=jnp.int32)


def behaviour_log_prob_fn(
    ctx: StepContext, params: nets.AgentParams, normalizer: normalization.RunningStats
) -> Callable[[jax.Array, jax.Array], jax.Array]:
    """(raw obs [M, D], raw action [M, A]) -> [M] log pi(action | obs) with fixed (behaviour) params."""

    def log_prob(obs: jax.Array, action: jax.Array) -> jax.Array:
        mean, log_std = ctx.networks.policy.apply(
            params.policy, normalization.normalize(normalizer, obs, clip=ctx.config.obs_clip)
        )
        return jax.lax.stop_gradient(nets.gaussian_log_prob(action, mean, log_std))

    return log_prob


def loss_config(config: PPOConfig) -> losses.LossConfig:
    """The loss settings of a config, by field name."""
    return losses.LossConfig(**{f: getattr(config, f) for f in losses.LossConfig._fields})


def sgd_minibatch_step(
    carry: tuple[nets.AgentParams, optax.OptState],
    minibatch: sym_lib.Samples,
    *,
    ctx: StepContext,
    behaviour: nets.AgentParams,
    normalizer: normalization.RunningStats,
) -> tuple[tuple[nets.AgentParams, optax.OptState], Metrics]:
    """Augments one minibatch [M] -> [M + k], takes one guarded Adam step on the device-averaged gradient."""
    params, opt_state = carry
    if ctx.num_mirrored > 0:
        assert ctx.symmetry is not None  # num_mirrored is 0 without one
        minibatch = sym_lib.augment_minibatch(
            minibatch,
            ctx.num_mirrored,
            ctx.symmetry,
            behaviour_log_prob_fn(ctx, behaviour, normalizer),
            ctx.config.mirror_weight_clip,
            ctx.config.mirror_logprob,
        )
    grad_fn = jax.value_and_grad(losses.ppo_loss, has_aux=True)
    (loss, metrics), grads = grad_fn(
        params,
        minibatch,
        ctx.networks,
        normalizer,
        loss_config(ctx.config),
        ctx.local_minibatch_size,
        None if ctx.symmetry is None else ctx.symmetry.action,
    )
    grads, metrics = pmean((grads, metrics), ctx.axis_name)
    if ctx.config.lr_schedule == "adaptive":  # rsl_rl: the KL of the policy before this step sets this step's lr
        lr = adaptive_learning_rate(current_learning_rate(opt_state), metrics["approx_kl"], ctx.config.desired_kl)
        opt_state = with_learning_rate(opt_state, lr)
    ok = jnp.isfinite(metrics["loss"]) & normalization.tree_all_finite(grads)
    # optax types params as nested arrays, lists and dicts; AgentParams is a pytree dataclass
    updates, new_opt_state = ctx.optimizer.update(grads, opt_state, params)  # pyright: ignore[reportArgumentType]
    new_params = optax.apply_updates(params, updates)  # pyright: ignore[reportArgumentType]
    params = jax.tree.map(lambda new, old: jnp.where(ok, new, old), new_params, params)
    opt_state = jax.tree.map(lambda new, old: jnp.where(ok, new, old), new_opt_state, opt_state)
    metrics = {name: jnp.where(ok, value, 0.0) for name, value in metrics.items()}
    metrics["grad_norm"] = jnp.where(ok, optax.tree.norm(grads), 0.0)
    # the rate this step used (the adaptive rule's, set above from this minibatch's KL): its mean over an iteration's
    # steps is the rate the iteration learned at, where ``learning_rate`` is the last one
    metrics["learning_rate_mean"] = jnp.where(ok, current_learning_rate(opt_state), 0.0)
    metrics["ok"] = ok.astype(jnp.float32)
    return (params, opt_state), metrics


def sgd_epoch(
    carry: tuple[nets.AgentParams, optax.OptState],
    key_shuffle: jax.Array,
    *,
    ctx: StepContext,
    batch: sym_lib.Samples,
    behaviour: nets.AgentParams,
    normalizer: normalization.RunningStats,
) -> tuple[tuple[nets.AgentParams, optax.OptState], Metrics]:
    """One pass over the local batch [N] in ``num_minibatches`` shuffled minibatches [M]."""
    n = batch.size
    perm = jax.random.permutation(key_shuffle, n)
    shuffled = jax.tree.map(
        lambda x: x[perm].reshape((ctx.config.num_minibatches, n // ctx.config.num_minibatches) + x.shape[1:]), batch
    )
    step = functools.partial(sgd_minibatch_step, ctx=ctx, behaviour=behaviour, normalizer=normalizer)
    return jax.lax.scan(step, carry, shuffled)


def advantage_batch(
    ctx: StepContext,
    behaviour: nets.AgentParams,
    normalizer: normalization.RunningStats,
    traj: rollout_lib.Transition,
    value_stats: value_norm.ValueStats | None = None,
) -> tuple[sym_lib.Samples, jax.Array]:
    """The rollout [T, B] -> the SGD batch [T * B] (obs, action, old log-prob, advantage, value target -- the raw
    lambda-return --; the mirrored behaviour log-probs where the config needs them) and the behaviour values V(s_t)
    [T, B] (denormalised with ``value_stats`` under ``normalize_value``).

    Values of s_t and of the TRUE next state s'_t (``traj.next_obs``, the terminal observation where an episode
    ended) under the behaviour critic, GAE with termination and truncation kept apart (``ppo.gae``), advantages
    normalised over all devices' samples.
    """
    config = ctx.config
    obs_norm = normalization.normalize(normalizer, traj.obs, clip=config.obs_clip)
    next_obs_norm = normalization.normalize(normalizer, traj.next_obs, clip=config.obs_clip)
    values = ctx.networks.value.apply(behaviour.value, obs_norm)  # [T, B]
    next_values = ctx.networks.value.apply(behaviour.value, next_obs_norm)  # [T, B]
    if config.normalize_value:
        assert value_stats is not None  # training_step passes the state's
        values, next_values = (value_norm.denormalize(value_stats, v) for v in (values, next_values))
    advantages, returns = gae_lib.compute_gae(
        traj.reward * config.reward_scaling,
        values,
        next_values,
        traj.termination,
        traj.truncation,
        config.discount,
        config.gae_lambda,
    )
    if config.normalize_advantage:
        count = float(advantages.size * ctx.num_devices)
        adv_mean = psum(jnp.sum(advantages), ctx.axis_name) / count
        adv_var = psum(jnp.sum(jnp.square(advantages - adv_mean)), ctx.axis_name) / count
        advantages = (advantages - adv_mean) / (jnp.sqrt(adv_var) + 1e-8)

    flat = lambda x: x.reshape((-1,) + x.shape[2:])  # [T, B, ...] -> [T * B, ...]
    batch = sym_lib.Samples(
        obs=flat(traj.obs),
        action=flat(traj.action),
        log_prob=flat(traj.log_prob),
        advantage=flat(advantages),
        target_value=flat(returns),
    )
    if ctx.num_mirrored > 0 and sym_lib.needs_behaviour_log_prob(config.mirror_logprob, config.mirror_weight_clip):
        assert ctx.symmetry is not None  # num_mirrored is 0 without one
        batch = sym_lib.mirror_log_probs(batch, ctx.symmetry, behaviour_log_prob_fn(ctx, behaviour, normalizer))
    return batch, values


def training_step(state: TrainingState, env_state: State, *, ctx: StepContext) -> tuple[TrainingState, State, Metrics]:
    """One PPO iteration (rollout, GAE, all epochs, normaliser update) on this device's envs [B_local].

    Pure; call under ``shard_map`` over ``ctx.axis_name`` (or with ``axis_name=None`` on one device).
    """
    config = ctx.config
    key_rollout, key_sgd, key_next = jax.random.split(state.rng, 3)
    behaviour = state.params
    env_ids = local_env_ids(ctx.num_local_envs, ctx.axis_name)

    env_state, traj, episodes = rollout_lib.collect_rollout(
        ctx.env,
        ctx.networks,
        behaviour,
        state.normalizer,
        env_state,
        key_rollout,
        config.unroll_length,
        env_ids,
        config.obs_clip,
    )
    batch, values = advantage_batch(ctx, behaviour, state.normalizer, traj, state.value_stats)
    diagnostics = {"explained_variance": explained_variance(values.reshape(-1), batch.target_value, ctx.axis_name)}
    value_stats, start_params = state.value_stats, state.params
    if config.normalize_value:  # PopArt: new statistics, the critic rescaled to keep its outputs, unit-scale targets
        finite = psum(jnp.sum(~jnp.isfinite(batch.target_value)), ctx.axis_name) == 0  # else keep the old ones
        new_stats = value_norm.update(state.value_stats, batch.target_value, ctx.axis_name)
        keep = lambda new, old: jax.tree.map(lambda a, b: jnp.where(finite, a, b), new, old)
        value_stats = keep(new_stats, state.value_stats)
        rescaled = value_norm.preserve_outputs(state.params.value, state.value_stats, new_stats)
        start_params = state.params.replace(value=keep(rescaled, state.params.value))
        batch = batch.replace(target_value=value_norm.normalize(value_stats, batch.target_value))
    # ---- epochs of minibatch SGD --------------------------------------------------------------------------------
    key_sgd_local = jax.random.fold_in(key_sgd, device_index(ctx.axis_name))
    keys_shuffle = jax.random.split(key_sgd_local, config.num_epochs)
    epoch = functools.partial(sgd_epoch, ctx=ctx, batch=batch, behaviour=behaviour, normalizer=state.normalizer)
    (params, opt_state), sgd_metrics = jax.lax.scan(epoch, (start_params, state.opt_state), keys_shuffle)
    # ---- observation statistics, shared between mirrored pairs ---------------------------------------------------
    normalizer, obs_skipped = state.normalizer, jnp.zeros(())
    if config.normalize_observations:
        mirror = ctx.symmetry.obs if (config.sym_normalization and ctx.symmetry is not None) else None
        normalizer, obs_skipped = normalization.update(state.normalizer, traj.obs, mirror, ctx.axis_name)

    num_ok = jnp.sum(sgd_metrics["ok"])
    num_total = config.num_epochs * config.num_minibatches
    skipped = jnp.asarray(num_total, jnp.int32) - num_ok.astype(jnp.int32)
    new_state = TrainingState(
        params=params,
        opt_state=opt_state,
        normalizer=normalizer,
        rng=key_next,
        env_steps=state.env_steps + config.steps_per_iteration,
        iteration=state.iteration + 1,
        num_updates=state.num_updates + num_ok.astype(jnp.int32),
        nan_skips=state.nan_skips + skipped,
        value_stats=value_stats,
    )
    denom = jnp.maximum(num_ok, 1.0)
    metrics = {name: jnp.sum(v) / denom for name, v in sgd_metrics.items() if name != "ok"}
    metrics["minibatch_samples"] = jnp.asarray((ctx.local_minibatch_size + ctx.num_mirrored) * ctx.num_devices)
    metrics["nan_skips"] = skipped
    metrics["obs_nonfinite"] = obs_skipped
    metrics["learning_rate"] = current_learning_rate(opt_state)
    metrics.update(diagnostics)
    metrics.update(std_by_group(ctx, behaviour, traj.obs[0, :1]))
    # how sensitive the policy is to a parameter step: its weights' size and the smallest std of its inputs (an input
    # scaled by 1 / std moves the action by as much)
    metrics["policy_param_norm"] = optax.tree.norm(behaviour.policy)
    metrics["obs_std_min"] = jnp.min(normalization.std(state.normalizer)[: ctx.networks.policy.input_size])
    metrics["reward"] = pmean(jnp.mean(traj.reward), ctx.axis_name)
    metrics["value"] = pmean(jnp.mean(values), ctx.axis_name)
    metrics.update({f"episode/{k}": v for k, v in psum(episodes, ctx.axis_name).items()})
    if ctx.symmetry is not None:
        metrics.update(symmetry_diagnostics(ctx, behaviour, state.normalizer, traj.obs))
    metrics["env_steps"] = new_state.env_steps
    metrics["iteration"] = new_state.iteration
    return new_state, env_state, metrics
