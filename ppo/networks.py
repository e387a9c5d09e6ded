"""Actor and critic MLPs (flax linen) and the Gaussian policy distribution.

Policy: a diagonal Gaussian over the raw action u in R^A, with an MLP mean and a STATE-INDEPENDENT learned log-std
vector (one parameter per action dimension, as in SB3 / rsl_rl PPO). The env receives ``clip(u, -1, 1)``; log-probs and
the (analytic) entropy are those of the unclipped Gaussian sample u, which is what the rollout stores, so the PPO
ratio is exact: clipping is part of the env, not of the policy, and needs no Jacobian term (a tanh squash would, and
its entropy has no closed form). Evaluation uses the deterministic action ``clip(mean, -1, 1)``. Clipping commutes
with the signed-permutation mirror g, so mirroring raw or clipped actions is the same.

Defaults follow the paper: 2 hidden layers of 64 units (tanh), for the actor and, separately, the critic (whose
sizes can be set on their own).

Symmetric std (``log_std_perm``, the action mirror's permutation): the log-std vector is the mirror average
0.5 (theta + theta[perm]) of a free vector theta, so sigma = sigma[perm] holds exactly and a mirror-symmetric policy
(mean and std) is representable; with a free vector even an exactly symmetric mean gives mirrored samples an
importance weight below 1 (ppo.symmetry). ``min_log_std`` is a floor on the log-std (exploration is never lost
entirely: the paper's reward R = 1 - NNI penalises the sampled residuals, i.e. the exploration noise itself).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING, Any, NamedTuple, Self, cast

import flax.linen as nn
import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

if TYPE_CHECKING:
    from ppo.config import PPOConfig
    from ppo.symmetry import Symmetry

LOG_STD_MIN = -5.0  # std >= 6.7e-3
LOG_STD_MAX = 1.0  # std <= 2.7

ACTIVATIONS: dict[str, Callable[[jax.Array], jax.Array]] = {
    "tanh": nn.tanh,
    "relu": nn.relu,
    "elu": nn.elu,
    "swish": nn.swish,
}


class MLP(nn.Module):
    """[..., D] -> [..., out_size]; orthogonal init (gain sqrt 2 hidden, ``out_scale`` last), zero biases."""

    hidden_sizes: Sequence[int]
    out_size: int
    activation: str = "tanh"
    out_scale: float = 1.0

    @nn.compact
    def __call__(self, x: jax.Array) -> jax.Array:
        act = ACTIVATIONS[self.activation]
        for i, width in enumerate(self.hidden_sizes):
            x = nn.Dense(width, kernel_init=nn.initializers.orthogonal(math.sqrt(2.0)), name=f"hidden_{i}")(x)
            x = act(x)
        return nn.Dense(self.out_size, kernel_init=nn.initializers.orthogonal(self.out_scale), name="out")(x)


class GaussianPolicy(nn.Module):
    """Normalised obs [..., D] -> (mean [..., A], log_std [..., A]); log_std from an (A,) parameter, mirror-averaged
    when ``log_std_perm`` is given, clipped to [``min_log_std``, LOG_STD_MAX]. With ``input_size`` the mean reads only
    obs[..., :input_size] (the rest are the critic's privileged inputs: an asymmetric actor-critic)."""

    action_size: int
    hidden_sizes: Sequence[int]
    activation: str
    init_log_std: float | tuple[float, ...]  # one value, or one per action dimension
    log_std_perm: tuple[int, ...] | None = None
    min_log_std: float = LOG_STD_MIN
    input_size: int | None = None

    @nn.compact
    def __call__(self, obs: jax.Array) -> tuple[jax.Array, jax.Array]:
        if self.input_size is not None:
            obs = obs[..., : self.input_size]
        mean = MLP(self.hidden_sizes, self.action_size, self.activation, out_scale=0.01, name="mean")(obs)
        init = lambda key, shape: jnp.broadcast_to(jnp.asarray(self.init_log_std, jnp.float32), shape)
        log_std = self.param("log_std", init, (self.action_size,))
        if self.log_std_perm is not None:
            log_std = 0.5 * (log_std + log_std[jnp.asarray(self.log_std_perm)])
        log_std = jnp.clip(log_std, self.min_log_std, LOG_STD_MAX)
        return mean, jnp.broadcast_to(log_std, mean.shape)

    if TYPE_CHECKING:  # flax types apply() for every module (and mutable=); this one's returns (mean, log_std)

        def apply(self, variables: Any, *args: Any, **kwargs: Any) -> tuple[jax.Array, jax.Array]: ...


class ValueNetwork(nn.Module):
    """Normalised obs [..., D] -> value [...]."""

    hidden_sizes: Sequence[int]
    activation: str

    @nn.compact
    def __call__(self, obs: jax.Array) -> jax.Array:
        return MLP(self.hidden_sizes, 1, self.activation, out_scale=1.0, name="value")(obs)[..., 0]

    if TYPE_CHECKING:  # flax types apply() for every module (and mutable=); this one's returns the values

        def apply(self, variables: Any, *args: Any, **kwargs: Any) -> jax.Array: ...


@struct.dataclass
class AgentParams:
    """Actor and critic parameters (flax variable dicts)."""

    policy: dict
    value: dict

    if TYPE_CHECKING:  # flax's struct.dataclass adds replace() at runtime

        def replace(self, **updates: Any) -> Self: ...


class Networks(NamedTuple):
    """The two modules; ``init`` builds ``AgentParams`` for observations of size ``obs_size``."""

    policy: GaussianPolicy
    value: ValueNetwork

    def init(self, key_params: jax.Array, obs_size: int) -> AgentParams:
        key_policy, key_value = jax.random.split(key_params)
        dummy = jnp.zeros((1, obs_size), jnp.float32)
        # flax types init() as FrozenDict or dict (flax_return_frozendict); it returns a dict
        policy, value = self.policy.init(key_policy, dummy), self.value.init(key_value, dummy)
        return AgentParams(policy=cast(dict, policy), value=cast(dict, value))


def check_std_floor(init_stds: Sequence[float], min_std: float) -> None:
    """The policy's std floor is positive and no higher than any initial std (ValueError, one line)."""
    if not 0.0 < min_std <= min(init_stds):
        raise ValueError(
            f"min_std={min_std!r} is out of range; allowed: a float in (0, {min(init_stds):g}] (> 0 and "
            "<= init_std and init_std_params)"
        )


def make_networks(
    action_size: int,
    hidden_sizes: Sequence[int],
    value_hidden_sizes: Sequence[int],
    activation: str,
    init_std: float | Sequence[float],
    log_std_perm: Sequence[int] | None,
    min_std: float,
    policy_input_size: int | None = None,
) -> Networks:
    """Actor (Gaussian, state-independent log-std initialised to log(init_std) -- one std, or one per action
    dimension --, mirror-tied over ``log_std_perm`` if given, floored at log(min_std); reading the first
    ``policy_input_size`` observations if given) and critic MLPs (``value_hidden_sizes``, every observation). The
    settings are ``ppo.config.PPOConfig``'s (``from_config`` passes them)."""
    if activation not in ACTIVATIONS:
        raise ValueError(f"activation must be one of {sorted(ACTIVATIONS)}, got {activation!r}")
    stds = (float(init_std),) if isinstance(init_std, (int, float)) else tuple(float(v) for v in init_std)
    if len(stds) not in (1, action_size):
        raise ValueError(f"init_std has {len(stds)} values; allowed: 1 or action_size={action_size}")
    check_std_floor(stds, min_std)
    perm = None if log_std_perm is None else tuple(int(i) for i in log_std_perm)
    init_log_std = math.log(stds[0]) if len(stds) == 1 else tuple(math.log(v) for v in stds)
    return Networks(
        policy=GaussianPolicy(
            action_size, tuple(hidden_sizes), activation, init_log_std, perm, math.log(min_std), policy_input_size
        ),
        value=ValueNetwork(tuple(value_hidden_sizes), activation),
    )


def gaussian_log_prob(action: jax.Array, mean: jax.Array, log_std: jax.Array) -> jax.Array:
    """log N(action; mean, diag(exp(2 log_std))) summed over the last axis: [..., A] -> [...]."""
    z = (action - mean) * jnp.exp(-log_std)
    return jnp.sum(-0.5 * jnp.square(z) - log_std - 0.5 * math.log(2.0 * math.pi), axis=-1)


def gaussian_entropy(log_std: jax.Array) -> jax.Array:
    """Differential entropy of the diagonal Gaussian: [..., A] -> [...]."""
    return jnp.sum(log_std + 0.5 * math.log(2.0 * math.pi * math.e), axis=-1)


def sample_action(key_action: jax.Array, mean: jax.Array, log_std: jax.Array) -> jax.Array:
    """Raw Gaussian sample u = mean + std * eps, [..., A] (not clipped)."""
    return mean + jnp.exp(log_std) * jax.random.normal(key_action, mean.shape, mean.dtype)


def env_action(raw_action: jax.Array) -> jax.Array:
    """What the env receives: clip(u, -1, 1)."""
    return jnp.clip(raw_action, -1.0, 1.0)


# ---- built from a training config (the one place: training and evaluation alike) ------------------------------------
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


def spec_from_config(
    config: PPOConfig,
    action_size: int,
    symmetry: Symmetry | None,
    action_groups: dict[str, np.ndarray] | None = None,
    policy_obs_size: int | None = None,
) -> dict[str, Any]:
    """``make_networks``' arguments for a config, in JSON types (``ppo.policy`` saves them with every checkpoint); the
    actor reads the first ``policy_obs_size`` observations (``policy_obs_size_of(env)``), the critic all."""
    if config.tie_log_std and symmetry is None:
        raise ValueError("tie_log_std=true needs an env with mirror maps (action_mirror_perm/sign)")
    perm = symmetry.action.perm if (config.tie_log_std and symmetry is not None) else None
    return {
        "action_size": int(action_size),
        "hidden_sizes": [int(n) for n in config.hidden_sizes],
        "value_hidden_sizes": [int(n) for n in config.value_hidden_sizes],
        "activation": str(config.activation),
        "init_std": list(initial_std(config, action_size, action_groups or {})),
        "log_std_perm": None if perm is None else [int(i) for i in np.asarray(perm)],
        "min_std": float(config.min_std),
        "policy_obs_size": policy_obs_size,
    }


def from_spec(spec: dict[str, Any]) -> Networks:
    """The networks of ``spec_from_config``'s arguments."""
    return make_networks(
        int(spec["action_size"]),
        spec["hidden_sizes"],
        spec["value_hidden_sizes"],
        spec["activation"],
        spec["init_std"],
        spec["log_std_perm"],
        float(spec["min_std"]),
        spec["policy_obs_size"],
    )


def from_config(
    config: PPOConfig,
    action_size: int,
    symmetry: Symmetry | None,
    action_groups: dict[str, np.ndarray] | None = None,
    policy_obs_size: int | None = None,
) -> Networks:
    """The actor and critic of a config (the one place they are built from it: training and evaluation alike)."""
    return from_spec(spec_from_config(config, action_size, symmetry, action_groups, policy_obs_size))
