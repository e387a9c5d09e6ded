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

from .conftest import NUM_ENVS, Compiled

K = 4


def test_held_action_equals_k_control_steps(l1):
    """k = 4 against the shared 200 Hz env on the same keys and the same (held) actions over 0.5 s: the same physics,
    the observation of every 4th control step, the mean reward, the pushes summed, and ``dt`` = 4 control steps."""
    env4 = make_env("l1", action_repeat=K)
    assert env4.dt == K * l1.env.dt == K * env4.control_dt
    c4 = Compiled(env4, chunk=l1.chunk // K)
    keys = jax.random.split(jax.random.PRNGKey(3), NUM_ENVS)
    # each env's first push begins within the chunk, at a different control step of a held action (10, 13, 16, ...)
    onset = jnp.arange(NUM_ENVS, dtype=jnp.int32) * 3 + 10
    early = lambda s: s.replace(info={**s.info, "push": s.info["push"]._replace(next_onset=onset)})
    s1, s4 = early(l1.reset(keys)), early(c4.reset(keys))
    a4 = np.random.default_rng(1).uniform(-0.2, 0.2, (NUM_ENVS, c4.chunk, env4.action_size)).astype(np.float32)
    s1, r1 = jax.device_get(l1.rollout(s1, jnp.asarray(np.repeat(a4, K, axis=1))))
    s4, r4 = jax.device_get(c4.rollout(s4, jnp.asarray(a4)))
    # compared while every control step of the env step ran alive (an env that falls under a push diverges after)
    first_fall = np.where(r1["done"].any(1), r1["done"].argmax(1), r1["done"].shape[1])
    ok = (np.arange(c4.chunk)[None] * K + K - 1) < first_fall[:, None]  # [B, env steps]
    assert ok.mean() > 0.5
    every_kth = lambda x: x[:, K - 1 :: K][ok]
    blocks = lambda x: x.reshape(NUM_ENVS, c4.chunk, K)[ok]
    np.testing.assert_allclose(r4["qpos"][ok], every_kth(r1["qpos"]), atol=1e-4)
    np.testing.assert_allclose(r4["obs"][ok], every_kth(r1["obs"]), rtol=1e-4, atol=1e-3)  # forces in N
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
