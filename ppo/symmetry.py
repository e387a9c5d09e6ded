"""Mirror maps and symmetric partial data augmentation (paper Sec. III-B).

A mirror map is a signed permutation ``f(x) = x[..., perm] * sign``: the sagittal reflection f of observations and
g_s of actions. For an MDP symmetry, ``f`` must be an involution (f(f(x)) = x), which is what makes normalisation
statistics shared between the two mirrored groups exactly f-invariant (``ppo.normalization``).

Augmentation: from each minibatch of M samples W_i = {S_i, A_i, Ad_i, V_i}, the first ``k = round(sym_ratio * M)``
(after the per-epoch random shuffle, i.e. a random subset) are copied as u(W_i) = {f(S_i), g(A_i), Ad_i, V_i} and
appended, giving M + k samples (sym_ratio = 1: every sample, the minibatch doubles). The old log-probability of a
mirrored sample, used in the PPO ratio, is the BEHAVIOUR policy's log pi_old(g(A_i) | f(S_i)), computed with the params
that collected the rollout; it is not copied from the original sample (rsl_rl copies it, which is only right for a
policy that is already symmetric).

Off-policy weight of a mirrored sample (``mirror_weight_clip`` = c_w > 0; 0: off, every weight 1). A mirrored pair
(f(S), g(A)) was drawn from the MIRRORED behaviour policy, with density pi_old(A | S), not from pi_old(. | f(S)). With
an asymmetric policy, delta = g(mu(S)) - mu(f(S)) != 0, the pair lies delta / sigma standard deviations off the mean,
and its policy gradient carries a zero-mean term of size |Ad delta| / sigma^2 that is pure noise (the advantage does
not correlate with delta). Left alone it grows as sigma shrinks and drowns the learning signal: measured on CPU (L1,
sym_ratio 0.5, 32 envs) the mirrored samples' clip fraction rose to 0.9 and the policy entropy collapsed, the
deterministic policy's episodes falling from 6.3 s to 2.3 s over 2.4M steps, where sym_ratio 0 kept a KL of 0.01. Each
mirrored sample's surrogate is therefore weighted by the truncated importance weight
w = min(c_w, pi_old(g(A) | f(S)) / pi_old(A | S)) (Retrace/ACER-style truncation; a stop-gradient constant): 1 for a
symmetric policy, where the augmentation is exactly the paper's, and small for the pairs the policy would not
produce. Original samples have w = 1. Measured with it (same CPU setting, docs/benchmarks.md): no KL growth (0.01, as
sym_ratio 0), the deterministic policy at 10.95 s after 4.2M steps (sym_ratio 0: 9.02 s after 5.6M; kernel alone
6.05 s; 32 episodes capped at 20 s each). The mean weight fell from 0.9 to 0.05 within 0.6M steps: the policy turns
asymmetric quickly, so at this scale most mirrored samples end up with little weight on the policy loss (they still
train the critic and the shared normaliser).
"""

from __future__ import annotations

from typing import Any, Callable, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct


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
class Minibatch:
    """One SGD minibatch (flat samples).

    Attributes:
      obs: [M, D] raw (unnormalised) observations S.
      action: [M, A] raw Gaussian samples A (before clipping to [-1, 1]).
      log_prob: [M] behaviour log pi_old(A | S).
      advantage: [M] GAE advantages Ad (already normalised if that is on).
      target_value: [M] lambda-returns V, the value targets.
      weight: [M] weight of each sample's policy surrogate (1 for originals; the truncated importance weight of a
        mirrored sample), or None for all ones.
    """

    obs: jax.Array
    action: jax.Array
    log_prob: jax.Array
    advantage: jax.Array
    target_value: jax.Array
    weight: jax.Array | None = None

    @property
    def size(self) -> int:
        return int(self.advantage.shape[0])


def num_mirrored(minibatch_size: int, sym_ratio: float) -> int:
    """Number k of mirrored copies added to a minibatch of ``minibatch_size`` samples: round(sym_ratio * M)."""
    if not 0.0 <= sym_ratio <= 1.0:
        raise ValueError(f"sym_ratio must be in [0, 1], got {sym_ratio}")
    return int(round(sym_ratio * minibatch_size))


def augment_minibatch(
    minibatch: Minibatch,
    k: int,
    symmetry: Symmetry,
    behaviour_log_prob: Callable[[jax.Array, jax.Array], jax.Array],
    weight_clip: float = 0.0,
) -> Minibatch:
    """Appends u(W) = {f(S), g(A), Ad, V} for the first ``k`` samples: [M, ...] -> [M + k, ...].

    Args:
      minibatch: M samples, already shuffled (so the first k are a uniformly random subset).
      k: static number of samples to mirror, 0 <= k <= M (see ``num_mirrored``).
      symmetry: the mirror maps f (obs) and g (action).
      behaviour_log_prob: ``(obs [k, D], action [k, A]) -> [k]`` log-prob under the behaviour policy (the params that
        collected the rollout), evaluated at the mirrored pair (f(S), g(A)).
      weight_clip: c_w > 0 weights each mirrored sample by min(c_w, exp(log pi_old(g(A) | f(S)) - log pi_old(A | S)))
        (module docstring); 0 gives every sample weight 1. For k > 0 the result always has ``weight`` set.
    """
    if k == 0:
        return minibatch
    if not 0 < k <= minibatch.size:
        raise ValueError(f"cannot mirror {k} of {minibatch.size} samples")
    obs_m = symmetry.obs(minibatch.obs[:k])
    action_m = symmetry.action(minibatch.action[:k])
    log_prob_m = behaviour_log_prob(obs_m, action_m)
    if weight_clip < 0.0:
        raise ValueError(f"weight_clip must be >= 0 (0: off), got {weight_clip}")
    if weight_clip > 0.0:
        log_w = jnp.minimum(log_prob_m - minibatch.log_prob[:k], jnp.log(weight_clip))
        weight_m = jax.lax.stop_gradient(jnp.exp(log_w))
    else:
        weight_m = jnp.ones_like(log_prob_m)
    originals = minibatch.weight if minibatch.weight is not None else jnp.ones_like(minibatch.log_prob)
    mirrored = Minibatch(
        obs=obs_m,
        action=action_m,
        log_prob=log_prob_m,
        advantage=minibatch.advantage[:k],
        target_value=minibatch.target_value[:k],
        weight=weight_m,
    )
    return jax.tree.map(lambda a, b: jnp.concatenate([a, b], axis=0), minibatch.replace(weight=originals), mirrored)
