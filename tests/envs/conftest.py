"""One compiled L1 env shared by the env tests: vmapped reset, and a rollout over given actions."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import pytest

from envs.registry import make_env

NUM_ENVS = 8
CHUNK = 100  # control steps per compiled call (0.5 s)


class Compiled:
    """An env with its jitted batched reset and a CHUNK-step rollout returning per-step records."""

    def __init__(self, env, chunk: int = CHUNK):
        self.env = env
        self.traces = 0
        self.reset = jax.jit(jax.vmap(env.reset))

        def rollout(state, actions):  # actions (T, A)
            self.traces += 1

            def body(s, a):
                s = env.step(s, a)
                d = s.pipeline_state
                return s, {
                    "obs": s.obs,
                    "reward": s.reward,
                    "done": s.done,
                    "metrics": s.metrics,
                    "xfrc": d.xfrc_applied[env.ids.torso_body, :3],
                    "qpos": d.qpos,
                }

            return jax.lax.scan(body, state, actions)

        self.rollout = jax.jit(jax.vmap(rollout))
        self.chunk = chunk

    def zeros(self, n: int = NUM_ENVS) -> jax.Array:
        return jnp.zeros((n, self.chunk, self.env.action_size))


@pytest.fixture(scope="session")
def l1() -> Compiled:
    return Compiled(make_env("l1"))
