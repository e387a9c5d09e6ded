"""Mirror maps and symmetric partial data augmentation (paper Sec. III-B).

A mirror map is a signed permutation ``f(x) = x[..., perm] * sign``: the sagittal reflection f of observations and
g_s of actions. For an MDP symmetry, ``f`` must be an involution (f(f(x)) = x), which is what makes normalisation
statistics shared between the two mirrored groups exactly f-invariant (``ppo.normalization``).

Augmentation: from each minibatch of M samples W_i = {S_i, A_i, Ad_i, V_i}, the first ``k = round(sym_ratio * M)``
(after the per-epoch random shuffle, i.e. a random subset) are copied as u(W_i) = {f(S_i), g(A_i), Ad_i, V_i} and
appended, giving M + k samples (sym_ratio = 1: every sample, the minibatch doubles).

Old log-probability of a mirrored sample (``mirror_logprob``), used in its PPO ratio:

* ``copy`` (default; rsl_rl, Abdolhosseini et al. 2019, "On Learning Symmetric Locomotion"): the original's
  log pi_old(A | S). A mirrored pair (f(S), g(A)) is a sample of the MIRRORED behaviour policy
  pi_old^g(a | s) = pi_old(g(a) | f(s)), whose density at the pair is exactly pi_old(A | S) (|det g| = 1). So the copied
  value is the true behaviour density of the mirrored data, for any policy, symmetric or not: the ratio is an honest
  importance ratio and the clip range a trust region around the mirrored behaviour policy.
* ``recompute`` (the paper read literally): the behaviour policy's own log pi_old(g(A) | f(S)). For an asymmetric
  policy this is not the density the pair was drawn from: the pair lies delta / sigma standard deviations from the
  behaviour mean (delta = g(mu(S)) - mu(f(S))), and its gradient carries a zero-mean term of size |Ad delta| / sigma^2
  that is pure noise; its ratios leave the clip range by orders of magnitude, which the dual clip of ``ppo.losses``
  bounds (docs/ablations.md, "PPO stability with mirrored samples"). The paper-literal configuration is
  ``mirror_logprob=recompute mirror_weight_clip=0 mirror_loss_coef=0 tie_log_std=false``.

Off-policy weight of a mirrored sample (``mirror_weight_clip`` = c_w > 0; 0: off, every weight 1): the surrogate of
each mirrored sample is weighted by the truncated importance weight w = min(c_w, pi_old(g(A) | f(S)) / pi_old(A | S))
(Retrace/ACER-style truncation; a stop-gradient constant): 1 for a symmetric policy, small for pairs the current policy
would not produce. It keeps ``recompute`` stable, but it also turns the augmentation off as soon as the policy is
asymmetric (docs/ablations.md, "PPO stability with mirrored samples").

The mirror loss (``ppo.losses.mirror_loss``, Yu et al. 2018) and the mirror-tied log-std (``ppo.networks``) act on the
policy directly; ``mirror_symmetry_index`` is the paper's MSI (Sec. V-C) used to measure the result.

References:
  Kasaei et al., "Learning Hybrid Locomotion Skills -- Learn to Exploit Residual Dynamics and Modulate Model-based
  Gait Control", Sec. III-B (symmetric partial data augmentation), Sec. V-C (MSI).
  Abdolhosseini et al. 2019, "On Learning Symmetric Locomotion" (the mirrored behaviour policy's density).
  Yu, Turk and Liu 2018, "Learning Symmetric and Low-Energy Locomotion" (the mirror loss).
  GitHub leggedrobotics/rsl_rl, ``rsl_rl/extensions/symmetry.py`` (augmentation and mirror loss in PPO).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING, Any, NamedTuple, Self

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

from ppo.settings import floats

MIRROR_LOGPROB = ("copy", "recompute")  # old log-prob of a mirrored sample (module docstring)
SYM_RATIO = floats(0.0, 1.0)  # mirrored samples per original sample (paper Sec. V-A: 0, 1/8, 1/4, 1/2, 1)


class MirrorMap(NamedTuple):
    """Signed permutation ``x -> x[..., perm] * sign`` on the last axis.

    Attributes:
      perm: (D,) int permutation.
      sign: (D,) float, entries +1 or -1.
    """

    perm: np.ndarray
    sign: np.ndarray

    def __call__(self, x: jax.Array) -> jax.Array:
        return x[..., self.perm] * jnp.asarray(self.sign, x.dtype)

    @property
    def size(self) -> int:
        return int(self.perm.shape[0])


def make_mirror_map(perm: Any, sign: Any) -> MirrorMap:
    """Validates and builds a ``MirrorMap``: ``perm`` a permutation, ``sign`` in {-1, +1}, and f an involution."""
    perm = np.asarray(perm, dtype=np.int32).reshape(-1)
    sign = np.asarray(sign, dtype=np.float32).reshape(-1)
    n = perm.shape[0]
    if sign.shape[0] != n:
        raise ValueError(f"mirror perm has {n} entries but sign has {sign.shape[0]}")
    if sorted(perm.tolist()) != list(range(n)):
        raise ValueError(f"mirror perm is not a permutation of range({n}): {perm.tolist()}")
    if not np.all(np.abs(sign) == 1.0):
        raise ValueError(f"mirror signs must be +1 or -1: {sign.tolist()}")
    if not (np.array_equal(perm[perm], np.arange(n)) and np.all(sign * sign[perm] == 1.0)):
        raise ValueError("mirror map is not an involution (f(f(x)) != x)")
    return MirrorMap(perm, sign)


class Symmetry(NamedTuple):
    """The MDP symmetry (f, g_s): ``obs`` acts on observations (D,), ``action`` on actions (A,)."""

    obs: MirrorMap
    action: MirrorMap


def symmetry_from_env(env: Any) -> Symmetry | None:
    """Reads ``obs_mirror_perm/sign`` and ``action_mirror_perm/sign`` from an env (wrappers forward them)."""
    try:
        obs_perm, obs_sign = env.obs_mirror_perm, env.obs_mirror_sign
        act_perm, act_sign = env.action_mirror_perm, env.action_mirror_sign
    except AttributeError:
        return None
    sym = Symmetry(make_mirror_map(obs_perm, obs_sign), make_mirror_map(act_perm, act_sign))
    if sym.obs.size != env.observation_size or sym.action.size != env.action_size:
        raise ValueError(
            f"mirror maps have sizes ({sym.obs.size}, {sym.action.size}) but the env has "
            f"(observation_size, action_size) = ({env.observation_size}, {env.action_size})"
        )
    return sym


@struct.dataclass
class Samples:
    """Flat samples: an iteration's whole batch [N] or one SGD minibatch [M] of it.

    Attributes:
      obs: [M, D] raw (unnormalised) observations S.
      action: [M, A] raw Gaussian samples A (before clipping to [-1, 1]).
      log_prob: [M] behaviour log pi_old(A | S).
      advantage: [M] GAE advantages Ad (already normalised if that is on).
      target_value: [M] lambda-returns V, the value targets.
      weight: [M] weight of each sample's policy surrogate (1 for originals; the truncated importance weight of a
        mirrored sample), or None for all ones.
      mirror_log_prob: [M] behaviour log pi_old(g(A) | f(S)) of each sample's mirror, computed once per iteration
        for the whole batch (``mirror_log_probs``), or None (then ``augment_minibatch`` computes it where needed).
    """

    obs: jax.Array
    action: jax.Array
    log_prob: jax.Array
    advantage: jax.Array
    target_value: jax.Array
    weight: jax.Array | None = None
    mirror_log_prob: jax.Array | None = None

    @property
    def size(self) -> int:
        return int(self.advantage.shape[0])

    if TYPE_CHECKING:  # flax's struct.dataclass adds replace() at runtime

        def replace(self, **updates: Any) -> Self: ...


def num_mirrored(minibatch_size: int, sym_ratio: float) -> int:
    """Number k of mirrored copies added to a minibatch of ``minibatch_size`` samples: round(sym_ratio * M)."""
    SYM_RATIO.check("sym_ratio", sym_ratio)
    return int(round(sym_ratio * minibatch_size))


def augment_minibatch(
    minibatch: Samples,
    k: int,
    symmetry: Symmetry,
    behaviour_log_prob: Callable[[jax.Array, jax.Array], jax.Array],
    weight_clip: float,
    mirror_logprob: str,
) -> Samples:
    """Appends u(W) = {f(S), g(A), Ad, V} for the first ``k`` samples: [M, ...] -> [M + k, ...].

    Args:
      minibatch: M samples, already shuffled (so the first k are a uniformly random subset).
      k: static number of samples to mirror, 0 <= k <= M (see ``num_mirrored``).
      symmetry: the mirror maps f (obs) and g (action).
      behaviour_log_prob: ``(obs [k, D], action [k, A]) -> [k]`` log-prob under the behaviour policy (the params that
        collected the rollout), evaluated at the mirrored pair (f(S), g(A)).
      weight_clip: c_w > 0 weights each mirrored sample by min(c_w, exp(log pi_old(g(A) | f(S)) - log pi_old(A | S)))
        (module docstring); 0 gives every sample weight 1. For k > 0 the result always has ``weight`` set.
      mirror_logprob: ``copy`` (the mirrored sample keeps the original's log pi_old(A | S)) or ``recompute``
        (log pi_old(g(A) | f(S)) from ``behaviour_log_prob``); module docstring.
    """
    if mirror_logprob not in MIRROR_LOGPROB:
        raise ValueError(f"mirror_logprob must be one of {', '.join(MIRROR_LOGPROB)}, got {mirror_logprob!r}")
    if weight_clip < 0.0:
        raise ValueError(f"weight_clip must be >= 0 (0: off), got {weight_clip}")
    if k == 0:
        return minibatch
    if not 0 < k <= minibatch.size:
        raise ValueError(f"cannot mirror {k} of {minibatch.size} samples")
    obs_m = symmetry.obs(minibatch.obs[:k])
    action_m = symmetry.action(minibatch.action[:k])
    recomputed = None
    if needs_behaviour_log_prob(mirror_logprob, weight_clip):
        recomputed = (
            minibatch.mirror_log_prob[:k]
            if minibatch.mirror_log_prob is not None
            else behaviour_log_prob(obs_m, action_m)
        )
    log_prob_m = minibatch.log_prob[:k] if mirror_logprob == "copy" else recomputed
    assert log_prob_m is not None  # "recompute" needs the behaviour log-prob: computed above
    if weight_clip > 0.0:
        assert recomputed is not None  # weight_clip > 0 needs the behaviour log-prob: computed above
        log_w = jnp.minimum(recomputed - minibatch.log_prob[:k], jnp.log(weight_clip))
        weight_m = jax.lax.stop_gradient(jnp.exp(log_w))
    else:
        weight_m = jnp.ones_like(log_prob_m)
    originals = minibatch.weight if minibatch.weight is not None else jnp.ones_like(minibatch.log_prob)
    mirrored = Samples(
        obs=obs_m,
        action=action_m,
        log_prob=log_prob_m,
        advantage=minibatch.advantage[:k],
        target_value=minibatch.target_value[:k],
        weight=weight_m,
    )
    return jax.tree.map(
        lambda a, b: jnp.concatenate([a, b], axis=0),
        minibatch.replace(weight=originals, mirror_log_prob=None),
        mirrored,
    )


def needs_behaviour_log_prob(mirror_logprob: str, weight_clip: float) -> bool:
    """Whether mirrored samples need log pi_old(g(A) | f(S)): for ``recompute`` and for the truncated weight."""
    return mirror_logprob == "recompute" or weight_clip > 0.0


def mirror_log_probs(
    batch: Samples, symmetry: Symmetry, behaviour_log_prob: Callable[[jax.Array, jax.Array], jax.Array]
) -> Samples:
    """``batch`` with ``mirror_log_prob`` = log pi_old(g(A) | f(S)) of every sample [N]: one batched forward pass of
    the behaviour policy per iteration, instead of one per minibatch and epoch (the value depends only on the
    rollout's params, so every epoch would recompute the same numbers)."""
    return batch.replace(mirror_log_prob=behaviour_log_prob(symmetry.obs(batch.obs), symmetry.action(batch.action)))


def mirror_symmetry_index(delta: jax.Array, delta_mirror: jax.Array, eps: float = 1e-8) -> jax.Array:
    """Mirrored Symmetry Index, paper eq. (MSI), Sec. V-C: [..., J] -> [...].

        MSI_t = ||delta_t - delta'_t||_1 / (0.5 (||delta_t||_1 + ||delta'_t||_1))

    ``delta``: the residuals applied at S_t; ``delta_mirror``: the residuals the policy gives on f(S_t), mapped back
    onto the same joints by the action mirror map. 0 for a mirror-symmetric policy, at most 2; 0 where both are 0.
    """
    num = jnp.sum(jnp.abs(delta - delta_mirror), axis=-1)
    den = 0.5 * (jnp.sum(jnp.abs(delta), axis=-1) + jnp.sum(jnp.abs(delta_mirror), axis=-1))
    return num / jnp.maximum(den, eps)


def mirrored_residuals(
    action: jax.Array, action_at_mirror: jax.Array, action_map: MirrorMap, residual_scale: Any
) -> tuple[jax.Array, jax.Array]:
    """(delta, delta') for the MSI from the policy's actions at S ([..., A]) and at f(S) ([..., A]).

    delta = S * clip(a)[:J] (what the env applies, ``envs.base``), delta' the same of g(a'): the residuals of the
    mirrored state's action mapped back onto the original joints. ``residual_scale``: (J,) saturations S_i, the first
    J action entries being the residuals (an env without residuals: all A entries with scale 1).
    """
    scale = jnp.asarray(residual_scale, jnp.float32)
    j = scale.shape[0]
    delta = jnp.clip(action, -1.0, 1.0)[..., :j] * scale
    delta_m = jnp.clip(action_map(action_at_mirror), -1.0, 1.0)[..., :j] * scale
    return delta, delta_m


def residual_scale_of(env: Any) -> np.ndarray:
    """The env's residual saturations S_i (``residual_scale``), or ones over all actions if it has none."""
    scale = getattr(env, "residual_scale", None)
    return np.ones(int(env.action_size), np.float32) if scale is None else np.asarray(scale, np.float32)
