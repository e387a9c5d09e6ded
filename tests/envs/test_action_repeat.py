"""``env.action_repeat``: one env step = k control steps with the action held (envs/base.py ``ComanEnv.step``)."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from brax.envs.base import State

from envs.base import ComanEnv
from envs.registry import make_env
from envs.wrappers import episode_steps

from .conftest import NUM_ENVS, OPTIONS_REPEAT, held_action_pair

K = OPTIONS_REPEAT


@pytest.mark.slow
def test_held_action_equals_k_control_steps(l1, l1_options):
    """k = 4 against the shared 200 Hz env on the same keys and the same (held) actions over 0.5 s: the same physics,
    the observation of every 4th control step, the mean reward, the pushes summed, and ``dt`` = 4 control steps.
    (The env under test also appends the privileged block, ``test_privileged_obs.py``: its first 38 are compared.)"""
    env4 = l1_options.env
    assert env4.action_repeat == K and env4.dt == K * l1.env.dt == K * env4.control_dt
    # each env's first push begins within the chunk, at a different control step of a held action (10, 13, 16, ...)
    onset = jnp.arange(NUM_ENVS, dtype=jnp.int32) * 3 + 10
    (s1, r1), (s4, r4), ok = held_action_pair(l1, l1_options, 3, onset)
    assert ok.mean() > 0.5
    every_kth = lambda x: x[:, K - 1 :: K][ok]
    blocks = lambda x: x.reshape(NUM_ENVS, l1_options.chunk, K)[ok]
    np.testing.assert_allclose(r4["qpos"][ok], every_kth(r1["qpos"]), atol=1e-4)
    obs = r4["obs"][..., : env4.policy_observation_size]
    np.testing.assert_allclose(obs[ok], every_kth(r1["obs"]), rtol=1e-4, atol=1e-3)  # forces in N
    np.testing.assert_allclose(r4["reward"][ok], blocks(r1["reward"]).mean(-1), atol=1e-6)
    assert blocks(r1["metrics"]["pushes"]).sum() == NUM_ENVS  # every env's first push is among the compared steps
    np.testing.assert_array_equal(r4["metrics"]["pushes"][ok], blocks(r1["metrics"]["pushes"]).sum(-1))
    np.testing.assert_allclose(r4["metrics"]["push_active"][ok], blocks(r1["metrics"]["push_active"]).mean(-1))
    assert r4["done"][ok].max() == 0
    alive = ok.all(1)
    np.testing.assert_array_equal(s4.info["step"][alive], s1.info["step"][alive])


class _Counting(ComanEnv):
    """The repeat of ``ComanEnv.step`` over a stand-in control step: reward 1, one push begun per step, a
    termination at the ``fall_at``-th control step."""

    def __init__(self, action_repeat: int, fall_at: int):  # no scene: only the repeat is under test
        self.action_repeat, self.fall_at = action_repeat, fall_at

    def _control_step(self, state, action):
        n = state.info["n"] + 1
        metrics = {**state.metrics, "pushes": jnp.ones(()), "push_active": jnp.ones(())}
        done = (n >= self.fall_at).astype(jnp.float32)
        return state.replace(obs=state.obs + 1.0, reward=jnp.ones(()), done=done, metrics=metrics, info={"n": n})


def _start():
    zero = jnp.zeros(())
    return State(None, jnp.zeros(2), zero, zero, {"pushes": zero, "push_active": zero}, {"n": jnp.zeros((), jnp.int32)})


def test_control_steps_after_a_termination_do_not_run():
    fell = jax.jit(_Counting(K, fall_at=2).step)(_start(), jnp.zeros(35))
    assert int(fell.info["n"]) == 2 and float(fell.done) == 1.0  # stopped at the terminal control step
    np.testing.assert_allclose(np.asarray(fell.obs), 2.0)  # the terminal observation
    assert float(fell.reward) == 2 / K and float(fell.metrics["pushes"]) == 2
    assert float(fell.metrics["push_active"]) == 2 / K
    alive = jax.jit(_Counting(K, fall_at=99).step)(_start(), jnp.zeros(35))
    assert int(alive.info["n"]) == K and float(alive.done) == 0.0 and float(alive.reward) == 1.0


def test_episode_cap_in_env_steps():
    class Env:
        action_repeat = K

    assert episode_steps(Env(), 4000) == 1000 and episode_steps(Env(), 4001) == 1001
    assert episode_steps(object(), 4000) == 4000  # no action_repeat: one env step per control step


def test_bad_action_repeat_is_refused():
    with pytest.raises(ValueError, match="action_repeat=0 is out of range; allowed: an integer >= 1"):
        make_env("l1", action_repeat=0)
    with pytest.raises((TypeError, ValueError), match="action_repeat"):
        make_env("l1", action_repeat=2.5)
