"""The Gaussian policy's log-std: mirror-tied (sigma = sigma[perm] exactly) and floored."""

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from envs.toy import MirrorPointMass
from ppo import networks as nets
from ppo.symmetry import symmetry_from_env

SYM = symmetry_from_env(MirrorPointMass())


def _networks(**kw):
    """The toy's 4-action networks with the given settings (the rest fixed here)."""
    settings = {
        "hidden_sizes": (16,),
        "value_hidden_sizes": (16,),
        "activation": "tanh",
        "init_std": 0.5,
        "log_std_perm": None,
        "min_std": 1e-3,
        **kw,
    }
    return nets.make_networks(4, **settings)


def _with_log_std(networks, theta):
    params = networks.policy.init(jax.random.PRNGKey(0), jnp.zeros((1, 6)))
    params = jax.tree.map(lambda x: x, params)
    params["params"]["log_std"] = jnp.asarray(theta, jnp.float32)
    return params


@pytest.mark.slow
def test_tied_log_std_is_the_mirror_average():
    theta = np.array([0.1, -0.3, -1.0, 0.4], np.float32)  # thrusters 2, 3 mirror each other
    tied = _networks(log_std_perm=SYM.action.perm)
    _, log_std = tied.policy.apply(_with_log_std(tied, theta), jnp.ones((2, 6)))
    np.testing.assert_allclose(log_std[0], [0.1, -0.3, -0.3, -0.3], rtol=1e-6)  # 0.5 (theta + theta[perm])
    np.testing.assert_array_equal(log_std[..., SYM.action.perm], log_std)  # sigma == sigma[perm], bitwise
    free = _networks()
    _, log_std = free.policy.apply(_with_log_std(free, theta), jnp.ones((2, 6)))
    np.testing.assert_allclose(log_std[0], theta, rtol=1e-6)
    # the gradient reaches both entries of a mirrored pair equally
    grad = jax.grad(lambda t: tied.policy.apply(_with_log_std(tied, t), jnp.ones((1, 6)))[1][0, 2])(theta)
    np.testing.assert_allclose(grad, [0.0, 0.0, 0.5, 0.5])


def test_log_std_floor():
    floored = _networks(min_std=0.1)
    _, log_std = floored.policy.apply(_with_log_std(floored, [-9.0, 0.0, -2.0, -3.0]), jnp.ones((1, 6)))
    np.testing.assert_allclose(log_std[0], [math.log(0.1), 0.0, -2.0, math.log(0.1)], rtol=1e-6)
    with np.testing.assert_raises(ValueError):
        _networks(init_std=0.5, min_std=0.6)


@pytest.mark.slow
def test_the_policy_reads_its_inputs_only_and_the_critic_all():
    """``policy_input_size`` (an asymmetric actor-critic): the actor's first layer sees the first 6 observations, the
    critic all 9; changing the last 3 moves the value, never the action."""
    asym = _networks(policy_input_size=6)
    params = asym.init(jax.random.PRNGKey(1), 9)
    assert params.policy["params"]["mean"]["hidden_0"]["kernel"].shape == (6, 16)
    assert params.value["params"]["value"]["hidden_0"]["kernel"].shape == (9, 16)
    obs = jax.random.normal(jax.random.PRNGKey(2), (5, 9))
    other = obs.at[:, 6:].add(1.0)
    mean, _ = asym.policy.apply(params.policy, obs)
    np.testing.assert_array_equal(asym.policy.apply(params.policy, other)[0], mean)
    assert np.abs(asym.value.apply(params.value, other) - asym.value.apply(params.value, obs)).min() > 0
    np.testing.assert_array_equal(asym.policy.apply(params.policy, obs[:, :6])[0], mean)  # the 6 alone act alike
