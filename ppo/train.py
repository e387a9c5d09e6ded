"""PPO with symmetric partial data augmentation: training state, the pure training step, and ``make_train``.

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

The settings and their defaults are ``ppo.config.PPOConfig`` (re-exported here).

Several seeds (``num_seeds`` = K > 1): every state array gets a leading seed axis and the training step is vmapped
over it inside the same jitted chunk; seed i starts from ``PRNGKey(seed + i)``, so it reproduces the one-seed run of
that seed (tested to float32 round-off).
"""

from __future__ import annotations

import dataclasses
import functools
import time
from collections.abc import Callable, Sequence
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
import optax
from brax.envs.base import Env, State
from flax import struct
from jax.sharding import Mesh, NamedSharding
from jax.sharding import PartitionSpec as P

from envs.wrappers import episode_steps, wrap_for_training
from ppo import gae as gae_lib
from ppo import losses, normalization, value_norm
from ppo import networks as nets
from ppo import rollout as rollout_lib
from ppo import symmetry as sym_lib
from ppo.config import ADAPTIVE_LR_BOUNDS, ADAPTIVE_LR_FACTOR, MAX_STEPS, PPOConfig  # noqa: F401 (re-exported)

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
    adaptive rule sets for the policy's KL is also the critic's (docs/learning.md, arm J)."""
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
    adam = opt_state[1]
    return adam.policy if isinstance(adam, PartState) else adam


def current_learning_rate(opt_state: optax.OptState) -> jax.Array:
    """The policy's learning rate of the last Adam step (the initial one before any), from ``make_optimizer``'s
    state."""
    return _policy_adam(opt_state).hyperparams["learning_rate"]


def with_learning_rate(opt_state: optax.OptState, lr: jax.Array) -> optax.OptState:
    """``opt_state`` with the policy's learning rate of the next Adam step set to ``lr`` (lr_schedule=adaptive)."""
    adam = _policy_adam(opt_state)
    adam = adam._replace(hyperparams={**adam.hyperparams, "learning_rate": jnp.asarray(lr)})
    if isinstance(opt_state[1], PartState):
        adam = opt_state[1]._replace(policy=adam)
    return (opt_state[0], adam)


def adaptive_learning_rate(lr: jax.Array, kl: jax.Array, desired_kl: float) -> jax.Array:
    """rsl_rl's adaptive-KL rule (rsl_rl/algorithms/ppo.py): lr / 1.5 when kl > 2 desired_kl, lr * 1.5 when
    0 < kl < desired_kl / 2, else unchanged; kept within ``ADAPTIVE_LR_BOUNDS``."""
    lo, hi = ADAPTIVE_LR_BOUNDS
    down = jnp.maximum(lo, lr / ADAPTIVE_LR_FACTOR)
    up = jnp.minimum(hi, lr * ADAPTIVE_LR_FACTOR)
    return jnp.where(kl > 2.0 * desired_kl, down, jnp.where((kl < 0.5 * desired_kl) & (kl > 0.0), up, lr))


def action_groups_of(env: Any) -> dict[str, np.ndarray]:
    """The env's action indices by group (``action_groups``: residual groups and kernel parameters), or {}."""
    return {name: np.asarray(idx, np.int32) for name, idx in (getattr(env, "action_groups", None) or {}).items()}


def policy_obs_size_of(env: Any) -> int | None:
    """How many leading observations the policy reads (``policy_observation_size``: the rest are the critic's
    privileged inputs), or None: all of them."""
    size = getattr(env, "policy_observation_size", None)
    return None if size is None or int(size) == int(env.observation_size) else int(size)


def initial_std(config: PPOConfig, action_size: int, action_groups: dict[str, np.ndarray]) -> tuple[float, ...]:
    """(A,) initial policy std: ``init_std``, and ``init_std_params`` on the env's kernel-parameter actions."""
    std = np.full(action_size, config.init_std)
    if config.init_std_params and "params" in action_groups:
        std[action_groups["params"]] = config.init_std_params
    return tuple(float(v) for v in std)


def make_networks(
    config: PPOConfig,
    action_size: int,
    symmetry: sym_lib.Symmetry | None,
    action_groups: dict[str, np.ndarray] | None = None,
    policy_obs_size: int | None = None,
) -> nets.Networks:
    """The actor and critic of a config (the one place they are built from it: training and evaluation alike); the
    actor reads the first ``policy_obs_size`` observations (``policy_obs_size_of(env)``), the critic all."""
    if config.tie_log_std and symmetry is None:
        raise ValueError("tie_log_std=true needs an env with mirror maps (action_mirror_perm/sign)")
    perm = symmetry.action.perm if (config.tie_log_std and symmetry is not None) else None
    return nets.make_networks(
        action_size,
        config.hidden_sizes,
        config.value_hidden_sizes,
        config.activation,
        initial_std(config, action_size, action_groups or {}),
        perm,
        config.min_std,
        policy_obs_size,
    )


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


def _psum(x: Any, axis_name: str | None) -> Any:
    return x if axis_name is None else jax.lax.psum(x, axis_name)


def _pmean(x: Any, axis_name: str | None) -> Any:
    return x if axis_name is None else jax.lax.pmean(x, axis_name)


def _device_index(axis_name: str | None) -> jax.Array:
    return jnp.zeros((), jnp.int32) if axis_name is None else jax.lax.axis_index(axis_name)


def local_env_ids(num_local_envs: int, axis_name: str | None) -> jax.Array:
    """[B_local] global ids of this device's envs."""
    return _device_index(axis_name) * num_local_envs + jnp.arange(num_local_envs, dtype=jnp.int32)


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


def symmetry_diagnostics(
    ctx: StepContext, params: nets.AgentParams, normalizer: normalization.RunningStats, obs: jax.Array
) -> Metrics:
    """How mirror-symmetric the policy is on the rollout states [..., D], with its mean actions (paper Sec. V-C):

    msi: mean MSI of the residuals; mirror_mse: mean over samples and action dims of delta^2 with
    delta = g(mu(S)) - mu(f(S)); delta_sigma_sq: mean over samples of sum_i (delta_i / sigma_i)^2 (how many standard
    deviations a mirrored sample lies off the policy: its importance weight decays like exp(-x / 2)).
    """
    sym = ctx.symmetry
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
    return _pmean(out, ctx.axis_name)


def explained_variance(values: jax.Array, returns: jax.Array, axis_name: str | None) -> jax.Array:
    """1 - Var(G - V) / Var(G) over all devices' samples [N] (1: the critic explains the returns; <= 0: no better
    than their mean)."""
    n = _psum(jnp.asarray(values.size, jnp.float32), axis_name)
    mean = lambda x: _psum(jnp.sum(x), axis_name) / n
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
    grads, metrics = _pmean((grads, metrics), ctx.axis_name)
    if ctx.config.lr_schedule == "adaptive":  # rsl_rl: the KL of the policy before this step sets this step's lr
        lr = adaptive_learning_rate(current_learning_rate(opt_state), metrics["approx_kl"], ctx.config.desired_kl)
        opt_state = with_learning_rate(opt_state, lr)
    ok = jnp.isfinite(metrics["loss"]) & normalization.tree_all_finite(grads)
    updates, new_opt_state = ctx.optimizer.update(grads, opt_state, params)
    new_params = optax.apply_updates(params, updates)
    params = jax.tree.map(lambda new, old: jnp.where(ok, new, old), new_params, params)
    opt_state = jax.tree.map(lambda new, old: jnp.where(ok, new, old), new_opt_state, opt_state)
    metrics = {name: jnp.where(ok, value, 0.0) for name, value in metrics.items()}
    metrics["grad_norm"] = jnp.where(ok, optax.tree.norm(grads), 0.0)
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
        adv_mean = _psum(jnp.sum(advantages), ctx.axis_name) / count
        adv_var = _psum(jnp.sum(jnp.square(advantages - adv_mean)), ctx.axis_name) / count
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
        finite = _psum(jnp.sum(~jnp.isfinite(batch.target_value)), ctx.axis_name) == 0  # else keep the old ones
        new_stats = value_norm.update(state.value_stats, batch.target_value, ctx.axis_name)
        keep = lambda new, old: jax.tree.map(lambda a, b: jnp.where(finite, a, b), new, old)
        value_stats = keep(new_stats, state.value_stats)
        rescaled = value_norm.preserve_outputs(state.params.value, state.value_stats, new_stats)
        start_params = state.params.replace(value=keep(rescaled, state.params.value))
        batch = batch.replace(target_value=value_norm.normalize(value_stats, batch.target_value))
    # ---- epochs of minibatch SGD --------------------------------------------------------------------------------
    key_sgd_local = jax.random.fold_in(key_sgd, _device_index(ctx.axis_name))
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
    metrics["reward"] = _pmean(jnp.mean(traj.reward), ctx.axis_name)
    metrics["value"] = _pmean(jnp.mean(values), ctx.axis_name)
    metrics.update({f"episode/{k}": v for k, v in _psum(episodes, ctx.axis_name).items()})
    if ctx.symmetry is not None:
        metrics.update(symmetry_diagnostics(ctx, behaviour, state.normalizer, traj.obs))
    metrics["env_steps"] = new_state.env_steps
    metrics["iteration"] = new_state.iteration
    return new_state, env_state, metrics


class Trainer:
    """A PPO trainer for one env and config over a set of devices (default: all, all hosts).

    Attributes:
      raw_env, env: the env and its training wrapping.
      config, networks, optimizer, symmetry, mesh.
    """

    def __init__(self, env: Env, config: PPOConfig, devices: Sequence[jax.Device] | None = None):
        devices = list(devices) if devices is not None else jax.devices()
        self.raw_env = env
        self.config = config
        self.mesh = Mesh(np.array(devices), (AXIS,))
        num_devices = len(devices)
        if config.num_envs % num_devices:
            raise ValueError(f"num_envs={config.num_envs} is not divisible by the {num_devices} devices")
        num_local_envs = config.num_envs // num_devices
        if (config.unroll_length * num_local_envs) % config.num_minibatches:
            raise ValueError(
                f"unroll_length * num_envs / devices = {config.unroll_length * num_local_envs} samples per device is "
                f"not divisible by num_minibatches={config.num_minibatches}"
            )
        self.symmetry = sym_lib.symmetry_from_env(env)
        if config.sym_ratio > 0 and self.symmetry is None:
            raise ValueError("sym_ratio > 0 needs an env with obs_mirror_perm/sign and action_mirror_perm/sign")
        self.env = wrap_for_training(env, episode_steps(env, config.episode_length), config.reset_refresh)
        self.obs_size = int(env.observation_size)
        self.action_size = int(env.action_size)
        self.action_groups = action_groups_of(env)
        self.networks = make_networks(
            config, self.action_size, self.symmetry, self.action_groups, policy_obs_size_of(env)
        )
        self.optimizer = make_optimizer(config)
        # one device: no collectives at all (the same numbers; a psum under the seed vmap can hang XLA:CPU)
        self.axis_name = AXIS if num_devices > 1 else None
        self.ctx = StepContext(
            self.env,
            self.networks,
            self.optimizer,
            config,
            self.symmetry,
            num_local_envs,
            num_devices,
            axis_name=self.axis_name,
            residual_scale=sym_lib.residual_scale_of(env),
            action_groups=self.action_groups,
        )
        self.num_seeds = config.num_seeds
        # with several seeds every array gets a leading seed axis [K, ...]; envs stay split over devices on axis 1
        env_spec = P(AXIS) if self.num_seeds == 1 else P(None, AXIS)
        self._env_spec = env_spec
        self._replicated = NamedSharding(self.mesh, P())
        self._sharded = NamedSharding(self.mesh, env_spec)
        one_seed = jax.jit(
            jax.shard_map(self._init_local, mesh=self.mesh, in_specs=P(), out_specs=(P(), P(AXIS)), check_vma=CHECK_VMA)
        )
        if self.num_seeds == 1:
            self._init = one_seed
        else:
            # K seeds: K runs of the one-seed program, stacked on a leading seed axis; not one vmapped program, whose
            # execution can hang XLA:CPU (docs/benchmarks.md, "Known problems"). Seed i is then exactly the one-seed
            # init of key i.
            stack = jax.jit(
                lambda parts: jax.tree.map(lambda *x: jnp.stack(x), *parts),
                out_shardings=(self._replicated, self._sharded),
            )
            self._init = lambda keys: stack([one_seed(keys[i]) for i in range(self.num_seeds)])
        self._chunks: dict[int, Callable] = {}
        self._abstract: tuple[TrainingState, State] | None = None
        self._compiled: dict[int, Any] = {}
        self.compile_times: dict[str, float] = {}  # of the last ``compile``: trace_s (tracing + lowering), xla_s

    # ---- state ------------------------------------------------------------------------------------------------
    def _seed_normalizer(self, obs: jax.Array) -> normalization.RunningStats:
        """Statistics of the reset observations [B, D] (and their mirrors): iteration 0 sees them normalised."""
        normalizer = normalization.init(self.obs_size)
        if self.config.normalize_observations:
            mirror = self.symmetry.obs if (self.config.sym_normalization and self.symmetry is not None) else None
            normalizer, _ = normalization.update(normalizer, obs, mirror, self.axis_name)
        return normalizer

    def _init_local(self, key: jax.Array) -> tuple[TrainingState, State]:
        key_params, key_env, key_train = jax.random.split(key, 3)
        params = self.networks.init(key_params, self.obs_size)
        env_ids = local_env_ids(self.ctx.num_local_envs, self.axis_name)
        env_state = self.env.reset(jax.vmap(lambda i: jax.random.fold_in(key_env, i))(env_ids))
        zero = jnp.zeros((), jnp.int32)
        normalizer = self._seed_normalizer(env_state.obs)
        state = TrainingState(
            params=params,
            opt_state=self.optimizer.init(params),
            normalizer=normalizer,
            rng=key_train,
            env_steps=zero,
            iteration=zero,
            num_updates=zero,
            nan_skips=zero,
            value_stats=value_norm.init(),
        )
        return state, env_state

    def _keys(self, seed: int) -> np.ndarray:
        """Host (numpy) keys, a valid replicated input on every process of a multi-host mesh: PRNGKey(seed), or with
        K seeds [K, 2] of PRNGKey(seed + i), so that seed i of a K-seed run is the one-seed run of seed + i."""
        if self.num_seeds == 1:
            return np.asarray(jax.random.PRNGKey(seed))
        return np.asarray(jax.vmap(jax.random.PRNGKey)(np.arange(seed, seed + self.num_seeds, dtype=np.uint32)))

    def init(self, seed: int) -> tuple[TrainingState, State]:
        """Fresh training state (replicated) and env state (sharded over envs) from an integer seed."""
        return self._init(self._keys(seed))

    def seed_slice(self, tree: Any, i: int) -> Any:
        """Seed ``i``'s part of a state or metrics tree (the tree itself for a one-seed trainer)."""
        return tree if self.num_seeds == 1 else jax.tree.map(lambda x: x[i], tree)

    def abstract_state(self) -> tuple[TrainingState, State]:
        """Shapes, dtypes and shardings of ``init``'s output, without running it (restore target; traced once, since
        the start-up's memory check and a resume's restore both ask)."""
        if self._abstract is None:
            shapes = jax.eval_shape(self._init, jax.ShapeDtypeStruct(self._keys(0).shape, jnp.uint32))
            attach = lambda sharding: lambda x: jax.ShapeDtypeStruct(x.shape, x.dtype, sharding=sharding)
            self._abstract = (
                jax.tree.map(attach(self._replicated), shapes[0]),
                jax.tree.map(attach(self._sharded), shapes[1]),
            )
        return self._abstract

    # ---- training ---------------------------------------------------------------------------------------------
    def _chunk_fn(self, capacity: int) -> Callable:
        """Jitted ``chunk(state, env_state, num_active)``: a scan of ``capacity`` iterations of which the first
        ``num_active`` (a traced int) run and the rest are skipped by ``lax.cond``, so that one executable serves
        every chunk length up to its capacity (a remainder before an eval or the end does not recompile)."""
        if capacity not in self._chunks:
            ctx = self.ctx

            step = functools.partial(training_step, ctx=ctx)
            if self.num_seeds > 1:
                step = jax.vmap(step)

            def chunk(state: TrainingState, env_state: State, num_active: jax.Array):
                def iteration(carry):
                    s, e, m = step(*carry)
                    return (s, e), m

                # one trace of the iteration: its jaxpr is the run branch and gives the skip branch's shapes (an
                # eval_shape for the shapes would trace the whole training step, MJX included, a second time)
                closed, out_shapes = jax.make_jaxpr(iteration, return_shape=True)((state, env_state))
                out_tree = jax.tree.structure(out_shapes)

                def run(carry):
                    out = jax.core.eval_jaxpr(closed.jaxpr, closed.consts, *jax.tree.leaves(carry))
                    return jax.tree.unflatten(out_tree, out)

                def skip(carry):
                    return carry, jax.tree.map(lambda x: jnp.zeros(x.shape, x.dtype), out_shapes[1])

                def body(carry, i):
                    return jax.lax.cond(i < num_active, run, skip, carry)

                (state, env_state), metrics = jax.lax.scan(body, (state, env_state), jnp.arange(capacity))
                return state, env_state, metrics

            mapped = jax.shard_map(
                chunk,
                mesh=self.mesh,
                in_specs=(P(), self._env_spec, P()),
                out_specs=(P(), self._env_spec, P()),
                check_vma=CHECK_VMA,
            )
            self._chunks[capacity] = jax.jit(mapped, donate_argnums=(0, 1))
        return self._chunks[capacity]

    def rollout_only_fn(self, num_iterations: int) -> Callable:
        """Jitted ``f(state, env_state) -> (env_state, reward_sum)``: ``num_iterations`` rollouts of this trainer
        (env, kernel, policy inference and sampling) with no GAE and no update, run the way ``train`` runs them
        (``shard_map`` over the same mesh, env state donated): the ceiling the training loop is measured against
        (``experiments.bench.train``)."""
        ctx = self.ctx

        def local(state: TrainingState, env_state: State):
            env_ids = local_env_ids(ctx.num_local_envs, ctx.axis_name)

            def body(carry, _):
                env_state, key = carry
                key, k = jax.random.split(key)
                env_state, traj, _ = rollout_lib.collect_rollout(
                    ctx.env,
                    ctx.networks,
                    state.params,
                    state.normalizer,
                    env_state,
                    k,
                    ctx.config.unroll_length,
                    env_ids,
                    ctx.config.obs_clip,
                )
                return (env_state, key), jnp.sum(traj.reward)

            (env_state, _), rewards = jax.lax.scan(body, (env_state, state.rng), None, length=num_iterations)
            return env_state, _psum(jnp.sum(rewards), ctx.axis_name)

        if self.num_seeds > 1:
            local = jax.vmap(local)
        mapped = jax.shard_map(
            local, mesh=self.mesh, in_specs=(P(), self._env_spec), out_specs=(self._env_spec, P()), check_vma=CHECK_VMA
        )
        return jax.jit(mapped, donate_argnums=(1,))

    def needs_compile(self, num_iterations: int) -> bool:
        """Whether ``compile(num_iterations, ...)`` has work to do (no executable of that capacity or more yet)."""
        return not any(c >= int(num_iterations) for c in self._compiled)

    def compile(self, num_iterations: int, state: TrainingState, env_state: State) -> float:
        """Ahead-of-time compiles a chunk of capacity ``num_iterations`` for these inputs (it then also serves any
        shorter chunk); returns the seconds it took (0 when one of at least that capacity exists).

        Impure (host timing); the compiled executable is cached and used by ``train``.
        """
        n = int(num_iterations)
        if any(c >= n for c in self._compiled):
            return 0.0
        t0 = time.perf_counter()
        lowered = self._chunk_fn(n).lower(state, env_state, np.int32(n))
        t1 = time.perf_counter()
        self._compiled[n] = lowered.compile()
        t2 = time.perf_counter()
        self.compile_times = {"trace_s": t1 - t0, "xla_s": t2 - t1}  # tracing + lowering, XLA's compile
        return t2 - t0

    def train(
        self, state: TrainingState, env_state: State, num_iterations: int
    ) -> tuple[TrainingState, State, Metrics]:
        """Runs ``num_iterations`` iterations in one jitted call (inputs donated). Metrics: [num_iterations] each.

        Uses the smallest compiled chunk of at least that capacity (compiling one of exactly ``num_iterations``
        if there is none)."""
        n = int(num_iterations)
        self.compile(n, state, env_state)
        capacity = min(c for c in self._compiled if c >= n)
        state, env_state, metrics = self._compiled[capacity](state, env_state, np.int32(n))
        if capacity > n:
            metrics = jax.tree.map(lambda x: x[:n], metrics)
        return state, env_state, metrics


def make_train(env: Env, config: PPOConfig, devices: Sequence[jax.Device] | None = None) -> Trainer:
    """Builds a ``Trainer``: ``state, env_state = t.init(seed)``; ``state, env_state, metrics = t.train(...)``."""
    return Trainer(env, config, devices)
