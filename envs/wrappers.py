"""Generic training wrappers for Brax-API envs: episode bookkeeping, vmap, auto-reset with the true terminal obs.

Training stack (``wrap_for_training``)::

    AutoResetWrapper( VmapWrapper( EpisodeWrapper(raw_env, episode_length) ) )

* ``EpisodeWrapper`` (per env) counts steps, ends an episode at the length cap and keeps termination and truncation
  apart: ``done = termination or truncation``, ``info['truncation'] = 1`` only when the cap ended an episode that did
  not terminate. It accumulates ``info['episode_metrics']`` (``return``, ``length`` and the sum of every raw
  ``state.metrics`` entry); at a step with ``done = 1`` these hold the finished episode's totals, and they are zeroed
  lazily at the following step (``info['episode_done']``), so a reader sees them exactly at the episode end.
* ``VmapWrapper`` maps reset/step over a leading env axis ``[B, ...]``.
* ``AutoResetWrapper`` (batched) replaces every env with ``done = 1`` by a reset state (new randomness, the raw env's
  whole ``info`` -- e.g. gait-kernel state -- reset too) and keeps the pre-reset observation in
  ``info['terminal_obs']``: the true s_{t+1} that a truncated transition must bootstrap from (what happens
  otherwise: GitHub google-deepmind/mujoco_playground issue 305). ``info['terminal_obs'] == obs`` wherever
  ``done == 0``. Each env carries its own reset key in ``info['reset_key']``, so an env's trajectory does not
  depend on which other envs share its batch (needed for multi-device reproducibility).

  Reset pool (``reset_refresh = N > 0``, the default): each env keeps one ready reset state in
  ``info['reset_pool']`` that a done env takes (a select, no physics), and the whole pool is redrawn from the envs'
  reset keys every N steps (1/N of a batched reset per step). Why: a batched ``reset`` costs a large fraction of a
  batched env step, and with thousands of envs some env ends in nearly every step, so resetting on demand would
  add a reset to almost every step (measured: docs/benchmarks.md, "Auto-reset"). An env that ends twice within one
  refresh period starts its second episode from the same state as its first; with N = 16 (80 ms at 200 Hz, k times
  that with ``action_repeat`` k) against episodes of seconds this is rare. ``reset_refresh = 0`` resets on demand:
  a fresh draw at every end, one batched ``reset`` in each step where any env ended (``lax.cond``). Brax's own
  ``AutoResetWrapper`` reuses each env's first state forever.

The raw env may expose ``obs_mirror_perm`` / ``action_mirror_sign`` ...; ``brax.envs.base.Wrapper.__getattr__``
forwards them.

Episode clocks (``clock_keys``, ``carry_clock``): the ``info`` entries that say where each env is in its episode --
the wrapper's step count and running totals, and the raw env's own ``clock_keys`` (the COMAN envs: the control-step
index and the push schedule) -- but not its physical state. A run resumed without its env state (a portable archive,
``ppo.checkpoint``) carries them onto fresh reset states, so that the population keeps the spread of episode ages and
push phases it had at the stop instead of starting every episode at once (a wave of simultaneous first pushes and
truncations). ``ppo.train_loop`` reads them through the wrappers' interface only.
"""

from __future__ import annotations

from typing import cast

import jax
import jax.numpy as jnp
from brax.envs.base import Env, State, Wrapper

# info keys owned by EpisodeWrapper that describe the transition that just happened; AutoResetWrapper keeps them
# from the stepped state instead of taking the reset state's zeros.
TRANSITION_INFO_KEYS: tuple[str, ...] = ("truncation", "episode_done", "episode_metrics")
# EpisodeWrapper's share of the episode clocks (module docstring): the age, and the transition keys, whose
# ``episode_done`` says whether the totals go on (0) or restart at the next step (1)
EPISODE_CLOCK_KEYS: tuple[str, ...] = ("steps", *TRANSITION_INFO_KEYS)


class EpisodeWrapper(Wrapper):
    """Step counter, length cap with truncation flag, per-episode return / length / metric sums (one env)."""

    def __init__(self, env: Env, episode_length: int):
        super().__init__(env)
        if episode_length < 1:
            raise ValueError(f"episode_length must be >= 1, got {episode_length}")
        self.episode_length = int(episode_length)

    @property
    def clock_keys(self) -> tuple[str, ...]:
        """The episode clocks (module docstring): this wrapper's and the raw env's ``clock_keys``, if it has any."""
        return EPISODE_CLOCK_KEYS + tuple(getattr(self.env, "clock_keys", ()))

    def reset(self, rng: jax.Array) -> State:
        state = self.env.reset(rng)
        zero = jnp.zeros_like(state.reward)
        state.info["steps"] = jnp.zeros(zero.shape, jnp.int32)
        state.info["truncation"] = zero
        state.info["episode_done"] = zero
        state.info["episode_metrics"] = {"return": zero, "length": zero, **{k: zero for k in state.metrics}}
        return state

    def step(self, state: State, action: jax.Array) -> State:
        fresh = state.info["episode_done"] > 0  # right after an episode end: start new totals
        nstate = self.env.step(state, action)
        steps = state.info["steps"] + 1
        termination = nstate.done
        at_cap = (steps >= self.episode_length).astype(termination.dtype)
        truncation = at_cap * (1.0 - termination)
        done = jnp.maximum(termination, at_cap)
        totals = state.info["episode_metrics"]
        restart = lambda total: jnp.where(fresh, 0.0, total)  # where, not a product: a NaN total must not survive
        new_totals = {
            "return": restart(totals["return"]) + nstate.reward,
            "length": restart(totals["length"]) + 1.0,
            **{k: restart(totals[k]) + nstate.metrics[k] for k in nstate.metrics if k in totals},
        }
        info = {
            **nstate.info,
            "steps": steps,
            "truncation": truncation,
            "episode_done": done,
            "episode_metrics": new_totals,
        }
        return nstate.replace(done=done, info=info)  # flax struct: replace() set at runtime  # pyright: ignore[reportAttributeAccessIssue]


class VmapWrapper(Wrapper):
    """Vectorises an env over a leading batch axis.

    ``reset(rng)`` takes either keys ``[B, 2]`` (one per env) or a single key ``(2,)`` that is split into
    ``batch_size`` keys.
    """

    def __init__(self, env: Env, batch_size: int | None = None):
        super().__init__(env)
        self.batch_size = batch_size

    def reset(self, rng: jax.Array) -> State:
        if rng.ndim == 1:
            if self.batch_size is None:
                raise ValueError("VmapWrapper.reset got one key but no batch_size")
            rng = jax.random.split(rng, self.batch_size)
        return jax.vmap(self.env.reset)(rng)

    def step(self, state: State, action: jax.Array) -> State:
        return jax.vmap(self.env.step)(state, action)


def _select(done: jax.Array, on_done: jax.Array, otherwise: jax.Array) -> jax.Array:
    """``where(done, on_done, otherwise)`` with ``done`` ``[B]`` broadcast over trailing axes of ``[B, ...]``."""
    mask = jnp.reshape(done > 0, done.shape + (1,) * (otherwise.ndim - done.ndim))
    return jnp.where(mask, on_done, otherwise)


class AutoResetWrapper(Wrapper):
    """Resets done envs and keeps the true terminal observation (batched state ``[B, ...]``); see the module doc.

    After ``step``: ``state.obs`` is the reset observation where ``done``, ``info['terminal_obs']`` is the
    observation the step actually reached; ``reward``, ``done``, ``metrics`` and the ``TRANSITION_INFO_KEYS`` describe
    the transition that was taken.

    Args:
      env: a batched env (``VmapWrapper``) whose reset takes keys ``[B, 2]``.
      reset_refresh: N > 0: done envs take a pooled reset state, the pool is redrawn every N steps; 0: a fresh
        ``reset`` whenever some env ended.
    """

    def __init__(self, env: Env, reset_refresh: int):
        super().__init__(env)
        if int(reset_refresh) < 0:
            raise ValueError(f"reset_refresh must be >= 0 (0: reset on demand), got {reset_refresh}")
        self.reset_refresh = int(reset_refresh)

    def _draw(self, reset_key: jax.Array) -> tuple[State, jax.Array]:
        """A batched reset from each env's own key stream; returns (states, advanced keys)."""
        keys = jax.vmap(jax.random.split)(reset_key)  # [B, 2, 2]
        return self.env.reset(keys[:, 1]), keys[:, 0]

    def reset(self, rng: jax.Array) -> State:
        if rng.ndim != 2:
            raise ValueError(f"AutoResetWrapper.reset expects per-env keys [B, 2], got shape {rng.shape}")
        state = self.env.reset(rng)
        # a reset-key stream separate from whatever the raw env derives from rng
        reset_key = jax.vmap(lambda k: jax.random.fold_in(k, 0x5E5E7))(rng)
        state.info["terminal_obs"] = state.obs
        if self.reset_refresh:
            pool, reset_key = self._draw(reset_key)
            state.info["reset_pool"] = pool
            state.info["pool_age"] = jnp.zeros(rng.shape[:1], jnp.int32)  # per env (all equal) so it shards with B
        state.info["reset_key"] = reset_key
        return state

    def step(self, state: State, action: jax.Array) -> State:
        own = ("terminal_obs", "reset_key", "reset_pool", "pool_age")
        # flax struct: replace() set at runtime
        inner = state.replace(info={k: v for k, v in state.info.items() if k not in own})  # pyright: ignore[reportAttributeAccessIssue]
        nstate = self.env.step(inner, action)
        done = nstate.done
        reset_key = state.info["reset_key"]
        keep = {k: nstate.info[k] for k in TRANSITION_INFO_KEYS if k in nstate.info}

        def merge(fresh: State) -> tuple:
            fresh = fresh.replace(info={**fresh.info, **keep})  # flax struct: replace() set at runtime  # pyright: ignore[reportAttributeAccessIssue]
            ps = jax.tree.map(lambda a, b: _select(done, a, b), fresh.pipeline_state, nstate.pipeline_state)
            info = jax.tree.map(lambda a, b: _select(done, a, b), fresh.info, nstate.info)
            return ps, _select(done, cast(jax.Array, fresh.obs), cast(jax.Array, nstate.obs)), info

        extra = {}
        if self.reset_refresh:
            pipeline_state, obs, info = merge(state.info["reset_pool"])
            age = state.info["pool_age"] + 1
            pool, reset_key = jax.lax.cond(
                jnp.max(age) >= self.reset_refresh, self._draw, lambda k: (state.info["reset_pool"], k), reset_key
            )
            extra = {"reset_pool": pool, "pool_age": jnp.where(age >= self.reset_refresh, 0, age)}
        else:

            def on_demand(key):
                fresh, carry_key = self._draw(key)
                return (*merge(fresh), _select(done, carry_key, key))

            pipeline_state, obs, info, reset_key = jax.lax.cond(
                jnp.any(done > 0),
                on_demand,
                lambda key: (nstate.pipeline_state, nstate.obs, nstate.info, key),
                reset_key,
            )
        info = {**info, **extra, "terminal_obs": nstate.obs, "reset_key": reset_key}
        # flax struct: replace() set at runtime
        return nstate.replace(pipeline_state=pipeline_state, obs=obs, info=info)  # pyright: ignore[reportAttributeAccessIssue]


def episode_clock(state: State, keys: tuple[str, ...]) -> dict:
    """The entries ``keys`` of ``state.info`` (an env's ``clock_keys``): where each env is in its episode."""
    return {k: state.info[k] for k in keys}


def carry_clock(fresh: State, clock: dict) -> State:
    """``fresh`` (e.g. a batch of reset states) with its episode clocks replaced by ``clock`` (``episode_clock`` of
    another state of the same batch shape): same physical states, the other population's ages and push phases."""
    return fresh.replace(info={**fresh.info, **clock})  # pyright: ignore[reportAttributeAccessIssue]


def event_metrics(env: Env) -> tuple[str, ...]:
    """The raw env's event metrics (``event_metrics``: per-step counts, e.g. pushes begun, whose per-episode totals
    are logged beside the per-step means), through any wrappers; () for an env that declares none."""
    return tuple(getattr(env, "event_metrics", ()))


def episode_steps(env: Env, control_steps: int) -> int:
    """An episode cap of ``control_steps`` control steps in env steps: ``ceil(control_steps / action_repeat)`` (an env
    without ``action_repeat`` steps once per control step)."""
    return -(-int(control_steps) // int(getattr(env, "action_repeat", 1)))


def wrap_for_training(env: Env, episode_length: int, reset_refresh: int) -> Env:
    """``AutoReset(Vmap(Episode(env)))``: reset takes per-env keys ``[B, 2]``, step takes actions ``[B, A]``."""
    return AutoResetWrapper(VmapWrapper(EpisodeWrapper(env, episode_length)), reset_refresh)


def wrap_for_eval(env: Env, episode_length: int) -> Env:
    """``Vmap(Episode(env))`` without auto-reset: each env plays one episode; track ``done`` yourself."""
    return VmapWrapper(EpisodeWrapper(env, episode_length))
