"""``Trainer``: the training step (``ppo.step``) for one env and config over a mesh of devices: the networks and the
optimiser built from the config, one ``shard_map`` over all devices (envs split, everything else replicated),
several iterations per jitted host call with donated buffers, ``num_seeds`` seeds stacked on a leading axis."""

from __future__ import annotations

import functools
import time
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING, Any, cast

import jax
import jax.numpy as jnp
import numpy as np
from brax.envs.base import Env, State
from jax.sharding import Mesh, NamedSharding
from jax.sharding import PartitionSpec as P

from envs.wrappers import carry_clock, episode_steps, wrap_for_training
from ppo import networks as nets
from ppo import normalization, value_norm
from ppo import rollout as rollout_lib
from ppo import symmetry as sym_lib
from ppo.collectives import psum
from ppo.config import PPOConfig
from ppo.optimizer import make_optimizer
from ppo.step import AXIS, CHECK_VMA, Metrics, StepContext, TrainingState, local_env_ids, training_step

if TYPE_CHECKING:
    import jax.core  # (imported by jax itself at runtime; this tells pyright)

AGE_STREAM = 0xA6E  # fold_in data of the seed key for random_initial_age's draws (beside its split into 3)


class Trainer:
    """A PPO trainer for one env and config over a set of devices (default: all, all hosts).

    Attributes:
      raw_env, env: the env and its training wrapping.
      config, networks, optimizer, symmetry, mesh.
    """

    # (jax.Device: jaxlib ships no stubs, so pyright sees a variable)
    def __init__(self, env: Env, config: PPOConfig, devices: Sequence[jax.Device] | None = None):  # pyright: ignore[reportInvalidTypeForm]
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
        self.episode_steps = episode_steps(env, config.episode_length)  # the cap in env steps
        self.env = wrap_for_training(env, self.episode_steps, config.reset_refresh)
        self.obs_size = int(cast(int, env.observation_size))  # brax's type allows a dict of sizes; not these envs'
        self.action_size = int(env.action_size)
        self.action_groups = nets.action_groups_of(env)
        self.networks = nets.from_config(
            config, self.action_size, self.symmetry, self.action_groups, nets.policy_obs_size_of(env)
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
        self.init_one_seed = one_seed  # key [2] -> one seed's (training state, env state); K seeds run it K times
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
        if self.config.random_initial_age:  # the wrapper's age only: the first truncations spread over one cap
            key_age = jax.random.fold_in(key, AGE_STREAM)  # a stream of its own: the other draws stay those of age 0
            age = lambda i: jax.random.randint(jax.random.fold_in(key_age, i), (), 0, self.episode_steps, jnp.int32)
            ages = jax.vmap(age)(env_ids)  # per global env id, as the reset keys: the same on any number of devices
            env_state = carry_clock(env_state, {"steps": ages})
        zero = jnp.zeros((), jnp.int32)
        normalizer = self._seed_normalizer(cast(jax.Array, env_state.obs))  # (an array: see rollout)
        state = TrainingState(
            params=params,
            opt_state=self.optimizer.init(params),  # optax: see ppo.step  # pyright: ignore[reportArgumentType]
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
            # (weak types kept: the chunk compiled ahead for it is the program init's own arrays would trace)
            attach = lambda sharding: (
                lambda x: jax.ShapeDtypeStruct(x.shape, x.dtype, sharding=sharding, weak_type=x.weak_type)
            )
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
            return env_state, psum(jnp.sum(rewards), ctx.axis_name)

        if self.num_seeds > 1:
            local = jax.vmap(local)
        mapped = jax.shard_map(
            local, mesh=self.mesh, in_specs=(P(), self._env_spec), out_specs=(self._env_spec, P()), check_vma=CHECK_VMA
        )
        return jax.jit(mapped, donate_argnums=(1,))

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


# (jax.Device: jaxlib ships no stubs, so pyright sees a variable)
def make_train(env: Env, config: PPOConfig, devices: Sequence[jax.Device] | None = None) -> Trainer:  # pyright: ignore[reportInvalidTypeForm]
    """Builds a ``Trainer``: ``state, env_state = t.init(seed)``; ``state, env_state, metrics = t.train(...)``."""
    return Trainer(env, config, devices)
