"""``toy``: a small, real, mirror-symmetric Brax env for smoke runs, benchmarks and tests of the PPO stack.

Like Brax's ``fast`` env, it lets the whole trainer (symmetry, NaN guard, checkpoints, CLIs) run on a CPU in seconds:
``python -m experiments.train scenario=toy``. It has nothing to do with the robot.

``MirrorPointMass`` is an unstable 2-D point mass (an inverted-pendulum-like drift ``k * p`` pushes it away from the
origin) that the policy must keep inside a square arena, with a reward ``1 - 0.5 NNI`` shaped like the paper's
eq. (5).
The arena is symmetric about the x axis (the sagittal plane of this toy), so the map

    f(s):   y -> -y, vy -> -vy, (distance to left wall) <-> (distance to right wall)
    g_s(a): fx -> fx, fy -> -fy, left thruster <-> right thruster

is an MDP automorphism: p(f(s), g(a), f(s')) = p(s, a, s') and r(f(s), g(a)) = r(s, a). It exposes the same mirror
attributes as the scenario envs (``obs_mirror_perm`` ... ``mirror_action``).
"""

from __future__ import annotations

from typing import cast

import jax
import jax.numpy as jnp
import numpy as np
from brax.envs.base import Env, State

WALL = 1.0  # half width of the arena [m]
DRIFT = 2.0  # unstable drift gain k in  p_dd = k p + F  [1/s^2]
DT = 0.05  # control step [s]
PUSH_STD = 0.5  # std of a random horizontal disturbance acceleration [m/s^2]


class MirrorPointMass(Env):
    """Point mass p = (x, y) with obs (6,) = [x, y, vx, vy, d_left, d_right] and action (4,) = [fx, fy, f_l, f_r].

    Args:
      nan_reward: poison every reward with NaN (``env.nan_reward=true``: exercises the trainer's NaN guard).
    """

    obs_mirror_perm = np.array([0, 1, 2, 3, 5, 4])
    obs_mirror_sign = np.array([1.0, -1.0, 1.0, -1.0, 1.0, 1.0], np.float32)
    action_mirror_perm = np.array([0, 1, 3, 2])
    action_mirror_sign = np.array([1.0, -1.0, 1.0, 1.0], np.float32)
    dt = DT

    def __init__(self, nan_reward: bool = False):
        self._nan_reward = bool(nan_reward)

    @property
    def observation_size(self) -> int:
        return 6

    @property
    def action_size(self) -> int:
        return 4

    @property
    def backend(self) -> str:
        return "toy"

    def mirror_obs(self, obs: jax.Array) -> jax.Array:
        return obs[..., self.obs_mirror_perm] * self.obs_mirror_sign

    def mirror_action(self, action: jax.Array) -> jax.Array:
        return action[..., self.action_mirror_perm] * self.action_mirror_sign

    def _obs(self, pos: jax.Array, vel: jax.Array) -> jax.Array:
        return jnp.concatenate([pos, vel, jnp.stack([WALL - pos[1], WALL + pos[1]])])

    def reset(self, rng: jax.Array) -> State:
        key_pos, key_vel, key_env = jax.random.split(rng, 3)
        pos = jax.random.uniform(key_pos, (2,), minval=-0.3, maxval=0.3)
        vel = jax.random.uniform(key_vel, (2,), minval=-0.1, maxval=0.1)
        zero = jnp.zeros(())
        return State(
            pipeline_state={"pos": pos, "vel": vel},  # brax: its own pipeline State  # pyright: ignore[reportArgumentType]
            obs=self._obs(pos, vel),
            reward=zero,
            done=zero,
            metrics={"nni": zero, "nonfinite": zero},
            info={"rng": key_env},
        )

    def step(self, state: State, action: jax.Array) -> State:
        action = jnp.clip(action, -1.0, 1.0)
        key_push, key_next = jax.random.split(state.info["rng"])
        physics = cast(dict[str, jax.Array], state.pipeline_state)  # this env's own: {"pos", "vel"}
        pos, vel = physics["pos"], physics["vel"]
        force = jnp.stack([action[0], action[1] + 0.5 * (action[2] - action[3])])
        acc = DRIFT * pos + 2.0 * force + PUSH_STD * jax.random.normal(key_push, (2,))
        vel = vel + DT * acc
        pos = pos + DT * vel
        obs = self._obs(pos, vel)
        nonfinite = 1.0 - jnp.all(jnp.isfinite(obs)).astype(jnp.float32)
        out = jnp.any(jnp.abs(pos) > WALL).astype(jnp.float32)
        nni = jnp.mean(jnp.abs(action))
        reward = 1.0 - 0.5 * nni
        if self._nan_reward:
            reward = reward * jnp.nan
        # like the scenario envs: a non-finite state terminates with a finite obs and reward instead of spreading NaN
        obs = jnp.where(nonfinite > 0, 0.0, obs)
        reward = jnp.where(nonfinite > 0, 0.0, reward) if not self._nan_reward else reward
        nni = jnp.where(nonfinite > 0, 0.0, nni)
        return state.replace(  # flax struct: replace() set at runtime  # pyright: ignore[reportAttributeAccessIssue]
            pipeline_state={"pos": pos, "vel": vel},
            obs=obs,
            reward=reward,
            done=jnp.maximum(out, nonfinite),
            metrics={**state.metrics, "nni": nni, "nonfinite": nonfinite},  # keys a wrapper added are kept
            info={**state.info, "rng": key_next},
        )
