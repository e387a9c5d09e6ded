"""Policy evaluation: rounds of ``num_envs`` parallel episodes played by one compiled function.

The deterministic policy acts with ``clip(mean(normalize(s)), -1, 1)`` (``ppo.networks``), the stochastic one with a
sample of the Gaussian; the kernel alone (``zero_act``) sends zero actions. The paper (Sec. V-A) reports the mean
episode duration of the deterministic policy over 1000 episodes.

Two drivers share one step (``_episode_step``; an episode's length counts every step up to and including the one
that terminates it, so an episode that falls at its k-th step lasts k steps):

* ``make_evaluator`` / ``evaluate_episodes``: a whole episode of at most ``episode_length`` steps in one jitted
  ``lax.scan`` (the periodic evaluation during training);
* ``make_player`` / ``run_episodes``: episodes of up to any length (the paper's 1000 s) advanced by jitted chunks of
  ``chunk_steps`` steps, with a host check between chunks that stops as soon as every episode has ended, a progress
  bar, per-env ``overrides`` of the reset state's ``info`` (a fixed push schedule, an observation-noise level: traced
  values, so one compiled function serves every force, direction and noise level), and optional per-step records
  (``record(state, action) -> {name: [B, ...]}``); with ``policies`` = K > 1 it plays K stacked policies of one
  architecture at once (``stacked_act``), each on the very same episodes (the reset keys repeated K times), in one
  program of K x ``num_envs`` envs; a ``state_file`` lets it pause between chunks (``should_stop``) and resume where
  it stopped, bit for bit, in a later process (the paper's 1000 x 1000 s over several time-limited calls). The
  commands (``experiments.evaluate``, ``experiments.render``, ``experiments.paper.radial``, ``.noise``,
  ``.behaviour``, ...) all run on it.

With the env's mirror maps, a network policy also gives the paper's MSI (eq. MSI, Sec. V-C; ``ppo.symmetry``) at every
step, averaged over each trajectory: ``msi_deterministic`` compares the mean residuals at S_t with the mean residuals
at f(S_t) mapped back; ``msi_stochastic`` does the same with actions sampled at S_t and at f(S_t) (independent
samples), as the paper's text defines it. Both are computed on the states of the episode being played.
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import json
import math
import os
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any, NamedTuple, cast

import jax
import jax.numpy as jnp
import numpy as np
from brax.envs.base import Env
from tqdm import tqdm

from envs.wrappers import VmapWrapper, wrap_for_eval
from ppo import networks as nets
from ppo import normalization
from ppo import symmetry as sym_lib

# act(act_args, obs [B, D], key) -> (env action [B, A], {metric: [B]}); act_args is a traced pytree (for a network
# policy: (policy params, normaliser)), so one compiled function serves every model of the same architecture.
Act = Callable[[Any, jax.Array, jax.Array], tuple[jax.Array, dict[str, jax.Array]]]


# dist(act_args, obs [N, B, D], key) -> (mean action [N, B, A], sampled action [N, B, A]), each an independent draw
Dist = Callable[[Any, jax.Array, jax.Array], tuple[jax.Array, jax.Array]]


def distribution_act(env: Env, dist: Dist, stochastic: bool = False) -> Act:
    """The policy of ``dist`` (its mean action, or a sample with ``stochastic``), clipped to the env's [-1, 1]. Adds
    ``msi_deterministic`` and ``msi_stochastic`` where the env has mirror maps (the policy is asked at S_t and f(S_t)
    in one call)."""
    symmetry = sym_lib.symmetry_from_env(env)
    scale = sym_lib.residual_scale_of(env)

    def act(act_args, obs, key):
        both = obs[None] if symmetry is None else jnp.stack([obs, symmetry.obs(obs)])
        mean, sample = dist(act_args, both, key)
        extra = {}
        if symmetry is not None:
            for name, a in (("msi_deterministic", mean), ("msi_stochastic", sample)):
                residuals, mirrored = sym_lib.mirrored_residuals(a[0], a[1], symmetry.action, scale)
                extra[name] = sym_lib.mirror_symmetry_index(residuals, mirrored)
        return nets.env_action(sample[0] if stochastic else mean[0]), extra

    return act


def network_act(env: Env, networks: nets.Networks, obs_clip: float, stochastic: bool = False) -> Act:
    """The trained policy; ``act_args = (policy_params, normalizer)``, with the MSI of ``distribution_act``."""

    def dist(act_args, obs, key):
        policy_params, normalizer = act_args
        mean, log_std = networks.policy.apply(policy_params, normalization.normalize(normalizer, obs, obs_clip))
        return mean, nets.sample_action(key, mean, log_std)

    return distribution_act(env, dist, stochastic)


def stacked_act(act: Act, k: int) -> Act:
    """``act`` for K policies at once: ``act_args`` stacked over a leading axis of K, obs [K * B, D] (policy i's envs
    at rows i * B .. (i + 1) * B - 1); every policy draws its noise from the same key, as it would alone."""

    def act_k(act_args, obs, key):
        a, extra = jax.vmap(act, in_axes=(0, 0, None))(act_args, obs.reshape(k, -1, obs.shape[-1]), key)
        return a.reshape(-1, a.shape[-1]), {name: v.reshape(-1) for name, v in extra.items()}

    return act_k


def zero_act(env: Env) -> Act:
    """The kernel alone: zero residuals and the kernel's default parameters (``act_args`` is ignored; pass ())."""
    size = int(env.action_size)

    def act(act_args, obs, key):
        del act_args, key
        return jnp.zeros((obs.shape[0], size), jnp.float32), {}

    return act


class EpisodeCarry(NamedTuple):
    """Per-env bookkeeping of a round of episodes ([B] each, ``state`` batched)."""

    state: Any
    alive: jax.Array  # 1 until the episode has ended (terminated or reached the cap)
    length: jax.Array  # steps taken, the terminating step included
    ret: jax.Array  # undiscounted return
    sums: dict  # per-metric sums over the episode's steps
    t: jax.Array  # () steps advanced so far
    max_steps: jax.Array  # () the cap (traced: a new cap does not recompile)
    key: jax.Array


def _episode_step(step_env, act: Act, act_args, carry: EpisodeCarry, record=None):
    """One control step of every env; a finished env keeps stepping but no longer counts."""
    key = jax.random.fold_in(carry.key, carry.t)
    action, extra = act(act_args, carry.state.obs, key)
    nstate = step_env(carry.state, action)
    live = (carry.alive > 0) & (carry.t < carry.max_steps)  # where, not a product: an ended env may step into NaN
    length = carry.length + live
    ret = jnp.where(live, carry.ret + nstate.reward, carry.ret)
    values = {**nstate.metrics, **extra}
    sums = {k: jnp.where(live, carry.sums[k] + values[k], carry.sums[k]) for k in carry.sums}
    alive = jnp.where(live, 1.0 - nstate.done, 0.0)
    out = record(carry.state, action) if record is not None else None
    return carry._replace(state=nstate, alive=alive, length=length, ret=ret, sums=sums, t=carry.t + 1), out


def _init_carry(
    env_reset, act: Act, act_args, key: jax.Array, num_envs: int, max_steps, overrides, copies: int = 1
) -> EpisodeCarry:
    """``num_envs`` fresh episodes, repeated ``copies`` times (one copy per stacked policy; the overrides too)."""
    key_reset, key_act = jax.random.split(key)
    rep = lambda x: jnp.tile(x, (copies,) + (1,) * (x.ndim - 1)) if copies > 1 else x
    state = env_reset(rep(jax.random.split(key_reset, num_envs)))
    if overrides:
        state = state.replace(info={**state.info, **jax.tree.map(rep, overrides)})
    num_envs *= copies
    zeros = jnp.zeros((num_envs,), jnp.float32)
    _, extra = act(act_args, state.obs, key_act)
    sums = {name: zeros for name in (*state.metrics, *extra)}
    return EpisodeCarry(
        state=state,
        alive=jnp.ones((num_envs,), jnp.float32),
        length=zeros,
        ret=zeros,
        sums=sums,
        t=jnp.zeros((), jnp.int32),
        max_steps=jnp.asarray(max_steps, jnp.int32),
        key=key_act,
    )


def _results(carry: EpisodeCarry) -> dict[str, jax.Array]:
    out = {"length": carry.length, "return": carry.ret}
    out.update({f"metric/{k}": v / jnp.maximum(carry.length, 1.0) for k, v in carry.sums.items()})
    return out


def make_evaluator(
    env: Env,
    networks: nets.Networks,
    episode_length: int,
    num_envs: int,
    obs_clip: float,
    stochastic: bool = False,
) -> Callable[[dict, normalization.RunningStats, jax.Array], dict[str, jax.Array]]:
    """Returns jitted ``evaluate(policy_params, normalizer, key) -> {'length', 'return', 'metric/<name>'}`` ([num_envs]
    each: episode length in steps, undiscounted return, per-step mean of each env metric over the episode; with mirror
    maps also 'metric/msi_deterministic' and 'metric/msi_stochastic'). One episode per env, one ``lax.scan``."""
    eval_env = wrap_for_eval(env, episode_length)
    act = network_act(env, networks, obs_clip, stochastic)

    def evaluate(policy_params: dict, normalizer: normalization.RunningStats, key: jax.Array) -> dict[str, jax.Array]:
        args = (policy_params, normalizer)
        carry = _init_carry(eval_env.reset, act, args, key, num_envs, episode_length, None)
        carry, _ = jax.lax.scan(
            lambda c, _: _episode_step(eval_env.step, act, args, c), carry, None, length=episode_length
        )
        return _results(carry)

    return jax.jit(evaluate)


def evaluate_episodes(
    evaluator: Callable,
    policy_params: dict,
    normalizer: normalization.RunningStats,
    num_episodes: int,
    num_envs: int,
    seed: int = 0,
) -> dict[str, np.ndarray]:
    """Runs ``ceil(num_episodes / num_envs)`` rounds of ``make_evaluator``; returns per-episode arrays
    [num_episodes]."""
    rounds = math.ceil(num_episodes / num_envs)
    key_eval = jax.random.PRNGKey(seed)
    results = [
        jax.device_get(evaluator(policy_params, normalizer, jax.random.fold_in(key_eval, r))) for r in range(rounds)
    ]
    return {k: np.concatenate([r[k] for r in results])[:num_episodes] for k in results[0]}


class EpisodePlayer(NamedTuple):
    """Jitted pieces of ``make_player``: ``init(act_args, key, max_steps, overrides) -> carry``,
    ``advance(act_args, carry) -> (carry, records [chunk_steps, B, ...] or None)``."""

    init: Callable
    advance: Callable
    results: Callable
    num_envs: int  # episodes of one round, per policy
    chunk_steps: int
    dt: float | None
    policies: int = 1  # K stacked policies (``stacked_act``), each on the same num_envs episodes
    record: Callable | None = None  # the per-step record function, if any
    resized: Callable[[int], EpisodePlayer] | None = None  # the same player for another num_envs (compiled on use)


def make_player(
    env: Env,
    act: Act,
    num_envs: int,
    chunk_steps: int = 200,
    record: Callable[[Any, jax.Array], dict[str, jax.Array]] | None = None,
    policies: int = 1,
) -> EpisodePlayer:
    """Chunked episodes of the raw scenario env ``env`` (no length cap but the traced ``max_steps``).

    ``record(state, action)`` (optional) gives per-step values of the state an action was taken in, e.g. the torso
    gravity vector for the behaviour figure; ``advance`` then returns them stacked over the chunk's steps.
    ``policies`` = K > 1: ``act`` is a one-policy ``Act`` played for K stacked ``act_args`` (``stacked_act``), each
    on the same ``num_envs`` episodes."""
    if policies > 1 and record is not None:
        raise ValueError("record is for one policy at a time (policies=1)")
    batched = VmapWrapper(env)
    one_policy = act  # (bound now: ``act`` is the stacked one below)
    resized = functools.lru_cache(lambda n: make_player(env, one_policy, n, chunk_steps, record, policies))
    if policies > 1:
        act = stacked_act(act, policies)

    def init(act_args, key, max_steps, overrides=None):
        return _init_carry(batched.reset, act, act_args, key, num_envs, max_steps, overrides, policies)

    def advance(act_args, carry):
        return jax.lax.scan(
            lambda c, _: _episode_step(batched.step, act, act_args, c, record), carry, None, length=chunk_steps
        )

    return EpisodePlayer(
        init=jax.jit(init),
        advance=jax.jit(advance, donate_argnums=1),
        results=jax.jit(_results),
        num_envs=num_envs,
        chunk_steps=chunk_steps,
        dt=getattr(env, "dt", None),
        policies=policies,
        record=record,
        resized=resized,
    )


class EvaluationPaused(Exception):
    """``run_episodes`` paused by its ``should_stop``: its state is in ``state_file``, and the same call (same player,
    policy, episodes, cap, seed and overrides) with the same ``state_file`` resumes it."""

    def __init__(
        self,
        state_file: Path,
        played_s: float,
        total_s: float,
        unit: str,
        so_far: list[tuple[int, int, float]],
        num_episodes: int,
    ):
        self.state_file, self.played_s, self.total_s = state_file, played_s, total_s
        self.so_far = so_far  # per policy: (episodes still running, episodes begun, their mean length so far)
        self.unit, self.num_episodes = unit, num_episodes
        super().__init__(f"paused after {played_s:.6g} of {total_s:.6g} {unit}; its state is in {state_file}")

    def so_far_line(self, names: list[str] | None = None) -> str:
        """What the pause already says of each policy: its episodes still running and begun, and the mean length of
        those begun, the running ones counted at their length now: once every episode has begun, a lower bound of the
        mean the evaluation will give (">="); before, episodes not begun may end sooner ("so far")."""
        names = names or [f"policy {i + 1}" for i in range(len(self.so_far))]
        parts = [
            f"{name}: {running} running, {begun} of {self.num_episodes} begun, mean "
            f"{'>=' if begun == self.num_episodes else 'so far'} {mean:.3g} {self.unit}"
            for name, (running, begun, mean) in zip(names, self.so_far)
        ]
        return "so far: " + "; ".join(parts)


def _so_far(
    results: list[dict],
    kept: tuple[dict[int, np.ndarray], list[str]] | None,
    policies: int,
    num_episodes: int,
    dt: float,
) -> list[tuple[int, int, float]]:
    """``EvaluationPaused.so_far``: per policy, of the finished rounds' episodes and those of the round in play
    (``kept``: its full-size kept leaves; None between rounds), at most ``num_episodes``: (still running, begun, the
    mean length x ``dt``)."""
    lengths = [np.asarray(r["length"]).reshape(policies, -1) for r in results]
    alive = [np.zeros(x.shape, bool) for x in lengths]
    if kept is not None:
        named = _named(*kept)
        lengths.append(np.asarray(named[".length"]).reshape(policies, -1))
        alive.append(np.asarray(named[".alive"]).reshape(policies, -1) > 0)
    if not lengths:
        return [(0, 0, 0.0)] * policies
    length = np.concatenate(lengths, axis=1)[:, :num_episodes]
    running = np.concatenate(alive, axis=1)[:, :num_episodes]
    return [(int(a.sum()), len(x), float(x.astype(np.float64).mean() * dt)) for x, a in zip(length, running)]


class PausedStateError(ValueError):
    """A ``state_file`` that holds an evaluation paused with other arguments (``str()``: one line)."""


def _fingerprint(player: EpisodePlayer, act_args: Any, num_episodes: int, max_steps: int, seed: int) -> dict:
    """What a paused evaluation must be resumed with: its sizes, seed and a digest of the policy's parameters."""
    digest = hashlib.sha256()
    for leaf in jax.tree.leaves(jax.device_get(act_args)):
        digest.update(np.ascontiguousarray(leaf).tobytes())
    sizes = {"num_envs": player.num_envs, "chunk_steps": player.chunk_steps, "policies": player.policies}
    return {**sizes, "num_episodes": num_episodes, "max_steps": max_steps, "seed": seed, "act_args": digest.hexdigest()}


# the fields of MJX's Data that its step reads (MuJoCo's mjSTATE_INTEGRATION: state, controls and applied forces); the
# others are what forward() computes from them at the next step. A paused evaluation keeps only these of its
# physics: a step of a ComanEnv computes nothing from a derived field of the state it starts from (the kernel reads
# its own sensor copy in ``info``; the tilting scene reads qpos) -- except after a non-finite step, which falls back
# to that state whole and ends the episode (its observation is then never used) -- so the resumed episodes go on
# exactly as they would have.
PHYSICS_INPUTS = (
    "time", "qpos", "qvel", "act", "history", "qacc_warmstart", "plugin_state", "ctrl", "qfrc_applied",
    "xfrc_applied", "eq_active", "mocap_pos", "mocap_quat", "userdata",
)  # fmt: skip


def _kept(carry: Any) -> list[tuple[int, str]]:
    """(leaf index in ``jax.tree.leaves`` order, key path) of every leaf of ``carry`` that a pause writes: everything
    but the derived fields of an MJX physics state (``PHYSICS_INPUTS``), which a resume takes from a fresh round's
    state instead. The paths go into the state file, so that a resume under a MuJoCo or JAX that orders or names the
    leaves otherwise is refused."""
    from mujoco import mjx

    mask = jax.tree.map(lambda _: True, carry)
    data = getattr(getattr(carry, "state", None), "pipeline_state", None)
    if isinstance(data, mjx.Data):
        fields = {
            f.name: jax.tree.map(lambda _, keep=f.name in PHYSICS_INPUTS: keep, getattr(data, f.name))
            for f in dataclasses.fields(cast(Any, data))  # (MJX's Data is a dataclass its stub does not declare)
        }
        mask = mask._replace(state=mask.state.replace(pipeline_state=data.replace(**fields)))
    paths = [jax.tree_util.keystr(path) for path, _ in jax.tree_util.tree_flatten_with_path(carry)[0]]
    return [(i, path) for i, (path, keep) in enumerate(zip(paths, jax.tree.leaves(mask))) if keep]


def _kept_leaves(carry: Any) -> tuple[dict[int, np.ndarray], list[str]]:
    """The leaves of ``carry`` that a pause writes (``_kept``), on the host by leaf index, and their key paths."""
    leaves, kept = jax.tree.leaves(carry), _kept(carry)
    got = jax.device_get([leaves[i] for i, _ in kept])
    return {i: np.asarray(x) for (i, _), x in zip(kept, got)}, [name for _, name in kept]


def _save_paused(
    path: Path,
    fingerprint: dict,
    next_round: int,
    done_steps: int,
    results: list,
    kept: tuple[dict[int, np.ndarray], list[str]] | None,
    rows: np.ndarray | None = None,
) -> None:
    """The evaluation's state, written whole or not at all (a temporary file renamed over ``path``): the finished
    rounds' results and, within a round, the kept leaves of its carry at the round's full size (``_kept_leaves``;
    compressed) and, in a compacted round, its rows in play."""
    keys = sorted(results[0]) if results else []
    arrays = {f"result_{r}_{i}": np.asarray(res[k]) for r, res in enumerate(results) for i, k in enumerate(keys)}
    state = {**fingerprint, "next_round": next_round, "done_steps": done_steps, "result_keys": keys}
    if kept is not None:
        leaves, paths = kept
        arrays.update({f"carry_{i}": x for i, x in leaves.items()})
        state.update(kept=sorted(leaves), kept_paths=paths)
    if rows is not None:
        arrays["rows_in_play"] = np.asarray(rows)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    with tmp.open("wb") as f:
        # (numpy's stub lets a ``**`` dict reach ``allow_pickle``; these keys are result_*, carry_* and state)
        np.savez_compressed(f, state=np.asarray(json.dumps(state)), **arrays)  # pyright: ignore[reportArgumentType]
    os.replace(tmp, path)


def _load_paused(path: Path, fingerprint: dict) -> tuple[int, int, list, dict[int, np.ndarray], list[str] | None, Any]:
    """(next round, its steps done, the finished rounds' results, the round's saved carry leaves by index and their
    key paths, or {} and None between rounds, and a compacted round's rows in play or None) of a paused evaluation;
    ``PausedStateError`` in one line when it was paused with other arguments."""
    with np.load(path) as data:
        state = json.loads(str(data["state"]))
        other = {k: (state.get(k), v) for k, v in fingerprint.items() if state.get(k) != v}
        if other:
            k, (saved, now) = next(iter(other.items()))
            raise PausedStateError(
                f"{path} holds an evaluation paused with {k}={saved!r}, not {now!r}; allowed: the same command that "
                "paused it, or another state file"
            )
        keys = state["result_keys"]
        results = [{k: data[f"result_{r}_{i}"] for i, k in enumerate(keys)} for r in range(state["next_round"])]
        leaves = {int(n.split("_")[1]): data[n] for n in data.files if n.startswith("carry_")}
        rows = data["rows_in_play"] if "rows_in_play" in data.files else None
    return state["next_round"], state["done_steps"], results, leaves, state.get("kept_paths"), rows


def _resumed(fresh: Any, saved: dict[int, np.ndarray], paths: list[str] | None, where: object) -> Any:
    """``fresh`` (a new round's carry) with the saved leaves of the paused one put back; ``PausedStateError`` where
    the leaves' key paths or shapes say the state is another player's (``where``: the state file, for the message)."""
    leaves, kept = jax.tree.leaves(fresh), _kept(fresh)
    if (
        paths != [name for _, name in kept]
        or sorted(saved) != [i for i, _ in kept]
        or any((leaves[i].shape, leaves[i].dtype) != (x.shape, x.dtype) for i, x in saved.items())
    ):
        raise PausedStateError(f"{where} holds episodes of another player; allowed: the command that paused it")
    restored = [jnp.asarray(saved[i]) if i in saved else x for i, x in enumerate(leaves)]
    return jax.tree.unflatten(jax.tree.structure(fresh), restored)


# Compaction (``run_episodes(compact=True)``): once most episodes of a round have ended, the envs in play step at a
# smaller batch. Its size follows from the round's alive episodes alone (the halving ladder of ``_compacted_size``),
# and at each new size every policy keeps its alive rows, then its first ended ones, in row order; a pause writes the
# rows in play, so a resumed round goes on with the very rows (and batch positions: sampled actions draw their noise
# by position) of an uninterrupted one. A compacted carry is a fresh round's carry of the smaller player with the kept
# leaves of the rows in play put back, as a resume does.
COMPACT_MIN_ENVS = 256  # the ladder's floor on an accelerator, all policies together: each size compiles once
COMPACT_MIN_ENVS_CPU = 8  # on a CPU, where a step's cost follows the batch: the tail at a few envs


def compact_floor(min_envs: int = 0) -> int:
    """The compaction ladder's floor: ``min_envs``, or for 0 the backend's (``COMPACT_MIN_ENVS`` on an accelerator,
    where a smaller batch steps little faster; ``COMPACT_MIN_ENVS_CPU`` on a CPU)."""
    if min_envs:
        return min_envs
    return COMPACT_MIN_ENVS_CPU if jax.default_backend() == "cpu" else COMPACT_MIN_ENVS


def _batched(carry: EpisodeCarry) -> set[int]:
    """Leaf indices of ``carry``'s per-env fields (the env state and the episode sums: not t, max_steps, key)."""
    mask = jax.tree.map(lambda _: True, carry)._replace(t=False, max_steps=False, key=False)
    return {i for i, per_env in enumerate(jax.tree.leaves(mask)) if per_env}


def _compacted_size(num_envs: int, most_alive: int, policies: int, min_envs: int) -> int:
    """The rows per policy for ``most_alive`` alive episodes (the most of any policy): the smallest of num_envs,
    ceil(num_envs / 2), ceil(num_envs / 4), ... that holds them and keeps at least ``min_envs`` envs in all."""
    size = num_envs
    while size > 1 and -(-size // 2) >= most_alive and -(-size // 2) * policies >= min_envs:
        size = -(-size // 2)
    return size


def _rows_in_play(alive: np.ndarray, policies: int, size: int) -> np.ndarray:
    """[policies * size] full-round rows: each policy's alive episodes, then its first ended ones, in row order."""
    blocks = alive.reshape(policies, -1) > 0
    per = blocks.shape[1]
    picks = [
        np.sort(np.concatenate([np.flatnonzero(b), np.flatnonzero(~b)])[:size]) + i * per for i, b in enumerate(blocks)
    ]
    return np.concatenate(picks)


def _merged(full: dict[int, np.ndarray] | None, rows: np.ndarray | None, carry: Any, batched: set[int]):
    """The kept leaves at the round's full size, on the host: ``full`` with the rows in play taken from ``carry``
    (``rows`` None: ``carry`` is the full round)."""
    leaves, paths = _kept_leaves(carry)
    if rows is None or full is None:
        return leaves, paths
    out = {}
    for i, x in leaves.items():
        if i in batched:
            out[i] = full[i].copy()
            out[i][rows] = x
        else:
            out[i] = x
    return out, paths


def _named(kept: dict[int, np.ndarray], paths: list[str] | None) -> dict[str, np.ndarray]:
    """A round's kept leaves by their key path (``paths``, in the leaves' index order)."""
    return dict(zip(paths or [], (kept[i] for i in sorted(kept))))


def _alive_of(kept: dict[int, np.ndarray], paths: list[str] | None, where: object) -> np.ndarray:
    """The ``alive`` leaf among a round's kept leaves (a file of another layout: refused as another player's)."""
    named = _named(kept, paths)
    if ".alive" not in named:
        raise PausedStateError(f"{where} holds episodes of another player; allowed: the command that paused it")
    return named[".alive"]


def _gathered(full: dict[int, np.ndarray], rows: np.ndarray, batched: set[int]) -> dict[int, np.ndarray]:
    return {i: (x[rows] if i in batched else x) for i, x in full.items()}


def _round_results(player: EpisodePlayer, carry: Any, kept: tuple[dict[int, np.ndarray], list[str]] | None) -> dict:
    """The round's per-episode results: of ``carry`` itself, or of the full-size kept leaves of a compacted round
    (the same jitted ``_results``, on a carry of the episode sums alone)."""
    if kept is None:
        return jax.device_get(player.results(carry))
    named = _named(*kept)
    sums = {p[len(".sums['") : -2]: x for p, x in named.items() if p.startswith(".sums['")}
    as_jax = lambda x: cast(jax.Array, jnp.asarray(x))
    sums_only = EpisodeCarry(
        state=None,
        alive=as_jax(named[".alive"]),
        length=as_jax(named[".length"]),
        ret=as_jax(named[".ret"]),
        sums={k: as_jax(x) for k, x in sums.items()},
        t=as_jax(named[".t"]),
        max_steps=as_jax(named[".max_steps"]),
        key=as_jax(named[".key"]),
    )
    return jax.device_get(player.results(sums_only))


def run_episodes(
    player: EpisodePlayer,
    act_args: Any,
    num_episodes: int,
    max_steps: int,
    seed: int = 0,
    overrides: Callable[[int], dict] | None = None,
    progress: bool = False,
    desc: str = "episodes",
    state_file: str | os.PathLike | None = None,
    should_stop: Callable[[float], bool] | None = None,
    identity: dict | None = None,
    compact: bool = False,
    compact_min_envs: int = 0,
    pace_log: bool = False,
) -> dict[str, Any]:
    """Plays ``num_episodes`` episodes of at most ``max_steps`` steps in rounds of ``player.num_envs``; returns
    per-episode arrays [num_episodes] (``length``, ``return``, ``metric/<name>``; with ``record``, ``records`` holds
    {name: [T, num_episodes, ...]} for the steps played, T the longest episode rounded up to whole chunks).

    ``overrides(round) -> {info key: [num_envs, ...] value}`` replaces entries of the reset state's ``info`` (traced).

    ``state_file`` (not with ``record``): after each chunk, ``should_stop(seconds)`` (an estimate of the wall time the
    next piece of work takes: the last chunk's run, plus, before a new size, the first init's wall time and the
    longest compile of a chunk so far) may pause the evaluation; its state (the rounds done, the episodes in play) is
    written there and ``EvaluationPaused`` raised. A call with the same arguments and ``state_file`` resumes it, each
    episode continuing from the very state it had, and deletes the file once every episode is done: the same results
    as one uninterrupted call. ``identity`` (JSON values: e.g. the scenario and env options the player was built for) is
    checked at the resume too.

    ``compact`` (not with ``record``): at the end of a chunk where no policy has more alive episodes than half its
    rows in play (rounded up), the round goes on at the smallest halving that holds them (``player.resized``; each
    new size compiles once), never below ``compact_min_envs`` envs in all (0: the backend's, ``compact_floor``), so
    that the long tail of a long cap costs about what its alive episodes cost. The episodes are the same; a batch of
    another size may round the physics otherwise, and sampled actions (``stochastic``, the sampled MSI) draw other
    noise than in a round played whole.

    ``pace_log``: one line on stderr for each stretch played at one batch size (at a compaction, a round's end, a
    pause): the envs, the simulated span, the wall time of its steps and their pace, and the compile before them where
    the size is new to this call, so that a long evaluation says what each batch size cost; and a ``compiled:`` line
    as each size's compile ends.
    """
    if compact and player.record is not None:
        raise ValueError("compact is for episodes without records (record=None)")
    rounds = math.ceil(num_episodes / player.num_envs)
    key_eval = jax.random.PRNGKey(seed)
    results, records = [], []
    start_round, start_steps, saved, saved_paths, saved_rows = 0, 0, {}, None, None
    path = Path(state_file) if state_file is not None else None
    fingerprint = {}
    if path is not None:
        fingerprint = {**_fingerprint(player, act_args, num_episodes, max_steps, seed), **(identity or {})}
    if path is not None:
        if player.record is not None:
            raise ValueError("state_file is for episodes without records (record=None)")
        if path.is_file():
            start_round, start_steps, results, saved, saved_paths, saved_rows = _load_paused(path, fingerprint)
    dt = player.dt or 1.0  # the progress unit: simulated seconds, or steps for an env without dt
    total = rounds * max_steps * dt
    unit = "sim s" if player.dt else "step"
    digits = 0 if total >= 10 else 2  # short episodes: "0.50/1.00 sim s", not "0/1"
    floor = compact_floor(compact_min_envs)
    ladder = lambda most: _compacted_size(player.num_envs, max(most, 1), player.policies, floor)
    # each batch size's chunk is compiled ahead of time, once per call, so that a chunk's wall time is its run alone:
    # the pause estimate and the pace are then the steps' own, and a new size's compile is known apart
    compiled: dict[int, Any] = {}  # batch size (per policy) -> its chunk, compiled in this call
    compile_of: dict[int, float] = {}  # batch size -> its chunk's compile time [s]
    init_s: list[float] = []  # the first init's wall time in this call (its compile included): a new size's too
    compile_s = lambda size: 0.0 if size in compiled else max(compile_of.values(), default=0.0) + init_s[0]
    chunk_s = 0.0  # the last chunk's wall time, its compile left out
    stretch: dict[str, Any] = {}  # ``pace_log``: the stretch played at one batch size (envs, sim span, chunk times)

    def advance(p: EpisodePlayer, carry: EpisodeCarry) -> tuple[EpisodeCarry, Any, float]:
        """(carry, records, the seconds spent compiling): ``p``'s chunk, compiled first where this call has not (or
        for other input types: the compiled chunk refuses them before it runs)."""
        fn = compiled.get(p.num_envs)
        if fn is not None:
            try:
                return (*fn(act_args, carry), 0.0)
            except TypeError:
                pass
        began = time.monotonic()
        fn = compiled[p.num_envs] = p.advance.lower(act_args, carry).compile()
        took = compile_of[p.num_envs] = time.monotonic() - began
        if pace_log:  # as soon as it is known (``gpu.sh evaluations`` starts the next evaluation on this line)
            tqdm.write(f"compiled: {p.policies} x {p.num_envs} envs' chunk in {took:.3g} s", file=sys.stderr)
        return (*fn(act_args, carry), took)

    def log_stretch() -> None:
        if pace_log and stretch.get("chunks"):
            chunks, wall, built = stretch["chunks"], stretch["wall_s"], stretch["compile_s"]
            tqdm.write(
                f"pace: round {stretch['round'] + 1}/{rounds}, {player.policies} x {stretch['envs']} envs, "
                f"{stretch['from']:g}-{stretch['to']:g} {unit}: {chunks} chunk{'s' * (chunks != 1)} of "
                f"{player.chunk_steps} steps in {wall:.1f} s ({1000 * wall / (chunks * player.chunk_steps):.3g} ms "
                f"per step{f'; its compile before them {built:.3g} s' if built else ''})",
                file=sys.stderr,
            )
        stretch.clear()

    with tqdm(
        total=total,
        unit=unit,
        desc=desc,
        disable=not progress,
        file=sys.stderr,
        dynamic_ncols=True,
        bar_format=f"{{l_bar}}{{bar}}| {{n:.{digits}f}}/{{total:.{digits}f}} {{unit}} "
        "[{elapsed}<{remaining}{postfix}]",
    ) as bar:

        def pause(next_round: int, done_steps: int, kept, rows=None) -> None:
            assert path is not None
            _save_paused(path, fingerprint, next_round, done_steps, results, kept, rows)
            log_stretch()
            so_far = _so_far(results, kept, player.policies, num_episodes, dt)
            raise EvaluationPaused(path, bar.n, total, unit, so_far, num_episodes)

        def stop(ahead: float) -> bool:
            return path is not None and should_stop is not None and should_stop(ahead)

        for r in range(start_round, rounds):
            key_r = jax.random.fold_in(key_eval, r)
            over = overrides(r) if overrides is not None else None
            cur, rows, full = player, None, None  # the player in play, its rows of the full round (None: all)

            def init(p: EpisodePlayer) -> EpisodeCarry:
                """A fresh carry of ``p`` for this round (its first rows of ``over``); the call's first init is timed,
                compile included, for the pause estimate."""
                began = time.monotonic()
                fresh = p.init(act_args, key_r, max_steps, jax.tree.map(lambda x: x[: p.num_envs], over))
                init_s[:] = init_s or [time.monotonic() - began]
                return fresh

            def compacted(kept: dict[int, np.ndarray], paths: list[str] | None, rows: np.ndarray, where: object):
                """A carry of ``rows`` (policy-major, as many per policy) from the round's full-size kept leaves."""
                small = cast(Callable[[int], EpisodePlayer], player.resized)(len(rows) // player.policies)
                fresh = init(small)
                if paths != [name for _, name in _kept(fresh)]:  # checked before the gather indexes the leaves
                    raise PausedStateError(
                        f"{where} holds episodes of another player; allowed: the command that paused it"
                    )
                return small, _resumed(fresh, _gathered(kept, rows, _batched(fresh)), paths, where)

            chunks, done_steps = [], 0
            if saved and r == start_round:  # the paused round: its episodes as they were
                assert path is not None
                done_steps = start_steps
                in_play = len(saved_rows) // player.policies if saved_rows is not None else player.num_envs
                if compact:
                    alive_full = _alive_of(saved, saved_paths, path)
                    size = ladder(int((alive_full.reshape(player.policies, -1) > 0).sum(axis=1).max()))
                    if size < in_play:  # where the uninterrupted round compacted after this chunk
                        saved_rows, in_play = _rows_in_play(alive_full, player.policies, size), size
                if compact and saved_rows is not None:
                    full, rows = saved, saved_rows
                    cur, carry = compacted(saved, saved_paths, rows, path)
                else:  # the whole round (a compacted pause resumed without compact: every row, as it was)
                    carry = _resumed(init(player), saved, saved_paths, path)
            else:
                carry = init(player)
            while done_steps < max_steps:
                began = time.monotonic()
                carry, rec, built = advance(cur, carry)
                done_steps += player.chunk_steps
                if rec is not None:
                    chunks.append(jax.device_get(rec))
                alive_rows = np.asarray(jax.device_get(carry.alive)) > 0
                chunk_s = time.monotonic() - began - built
                span = min(done_steps, max_steps) * dt
                if not stretch:
                    stretch.update(round=r, envs=cur.num_envs, chunks=0, wall_s=0.0, compile_s=0.0)
                    stretch["from"] = round((done_steps - player.chunk_steps) * dt, 6)
                stretch.update(chunks=stretch["chunks"] + 1, wall_s=stretch["wall_s"] + chunk_s, to=round(span, 6))
                stretch["compile_s"] += built
                alive = int(np.sum(alive_rows))
                bar.n = r * max_steps * dt + span
                bar.set_postfix(round=f"{r + 1}/{rounds}", alive=alive)
                if alive == 0:
                    break
                if done_steps >= max_steps:
                    continue
                size = ladder(int(alive_rows.reshape(player.policies, -1).sum(axis=1).max())) if compact else 0
                if stop(chunk_s + (compile_s(size) if 0 < size < cur.num_envs else 0.0)):
                    pause(r, done_steps, _merged(full, rows, carry, _batched(carry)), rows)
                if 0 < size < cur.num_envs:
                    log_stretch()
                    full, paths = _merged(full, rows, carry, _batched(carry))
                    rows = _rows_in_play(_alive_of(full, paths, "a compaction"), player.policies, size)
                    cur, carry = compacted(full, paths, rows, "a compaction")
            bar.n = (r + 1) * max_steps * dt
            bar.refresh()
            log_stretch()
            result = _round_results(
                player, carry, None if rows is None else _merged(full, rows, carry, _batched(carry))
            )
            if player.policies > 1:  # [K * B] -> [K, B]
                result = {k: v.reshape(player.policies, -1) for k, v in result.items()}
            results.append(result)
            if chunks:
                records.append({k: np.concatenate([c[k] for c in chunks]) for k in chunks[0]})
            # the next round's first chunk, plus a compile where this call has not run the full batch yet
            if r + 1 < rounds and stop(chunk_s + compile_s(player.num_envs)):
                pause(r + 1, 0, None)
    if path is not None and path.is_file():
        path.unlink()  # done: a later call starts afresh
    out: dict[str, Any] = {k: np.concatenate([r[k] for r in results], axis=-1)[..., :num_episodes] for k in results[0]}
    if records:
        steps = max(r[next(iter(r))].shape[0] for r in records)
        pad = lambda x: np.concatenate([x, np.repeat(x[-1:], steps - x.shape[0], axis=0)]) if x.shape[0] < steps else x
        out["records"] = {k: np.concatenate([pad(r[k]) for r in records], axis=1)[:, :num_episodes] for k in records[0]}
    return out
