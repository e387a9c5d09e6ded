"""``env.action_filter``: a first-order low-pass of the policy's action at the control rate (envs/base.py).

The physics side (the filtered env under actions a_t equals the plain env under the filtered sequence) is checked by
``test_action_repeat.py`` and ``test_privileged_obs.py``, whose shared options env has the filter on
(``held_action_pair``); this file checks the filter's state and its range."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from envs import mirror
from envs.base import ComanEnv

from .conftest import NUM_ENVS, OPTIONS_FILTER, low_pass


@pytest.mark.slow
def test_filter_state_starts_at_zero_follows_the_recursion_and_mirrors_with_the_action(l1, l1_options):
    env = l1_options.env
    assert (
        env.action_filter == OPTIONS_FILTER
        and "action_filter" not in l1.reset(jax.random.split(jax.random.PRNGKey(0), NUM_ENVS)).info
    )  # off in the plain env: no state at all
    keys = jax.random.split(jax.random.PRNGKey(7), NUM_ENVS)
    state = l1_options.reset(keys)
    np.testing.assert_array_equal(np.asarray(state.info["action_filter"]), 0.0)
    k = env.action_repeat
    held = np.random.default_rng(7).uniform(-0.3, 0.3, (NUM_ENVS, l1_options.chunk, env.action_size))
    held[1] = np.asarray(mirror.mirror_action(jnp.asarray(held[0])))  # env 1 acts as env 0's mirror image
    end, rec = jax.device_get(l1_options.rollout(state, jnp.asarray(held, jnp.float32)))
    applied = low_pass(np.repeat(held, k, axis=1), OPTIONS_FILTER)
    alive = rec["done"].sum(1) == 0
    assert alive.sum() >= NUM_ENVS // 2
    np.testing.assert_allclose(end.info["action_filter"][alive], applied[alive, -1], atol=1e-6)
    # the state lives in action space: the mirrored actions' filter state is the mirror of the original's
    assert alive[0] and alive[1]
    np.testing.assert_allclose(
        end.info["action_filter"][1], np.asarray(mirror.mirror_action(end.info["action_filter"][0])), atol=1e-6
    )
    # the last held action is passed with weight 1 - (1 - alpha)^k (k control steps of it), not in full
    w = 1.0 - (1.0 - OPTIONS_FILTER) ** k
    prev = applied[:, -k - 1]
    np.testing.assert_allclose(end.info["action_filter"][alive], (w * held[:, -1] + (1 - w) * prev)[alive], atol=1e-6)


@pytest.mark.parametrize("alpha", [0.0, -0.1, 1.5])
def test_filter_out_of_range_is_refused(alpha):
    with pytest.raises(ValueError, match=r"action_filter=.* is out of range; allowed: a float in \(0, 1\]"):
        ComanEnv(action_filter=alpha)
