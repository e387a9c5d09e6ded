"""Closed loop on the flat scene in MJX (CPU): the kernel alone walks in place and survives pushes.

The L1 env with zero actions (no residuals, the kernel's default parameters), no initial noise and no random pushes,
one jitted ``lax.scan`` over 30 s of simulation vmapped over 8 envs: env b gets one 25 ms push of 150 N at t = 2 s
at the torso (DWYTorso) from b x 45 degrees. All 8 must stay up (pelvis above 0.35 m) for the whole 30 s with the
feet alternating contact, and walk in place once the push is absorbed. Sensors are the env's (envs.sensors: MJX
contact forces, exact whole-body COM).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import kernel
from envs import pushes
from envs.registry import make_env

pytestmark = pytest.mark.slow  # every test here compiles the robot env or the kernel loop

SIM_SECONDS = 30.0
PUSH_TIME = 2.0  # [s]
PUSH_FORCE = 150.0  # [N]
SETTLED = 5.0  # [s] the push is absorbed by then; in-place drift is measured from here
CONTACT_FORCE = 20.0  # [N] a foot carrying more than this is in contact
NUM_ENVS = 8


@pytest.fixture(scope="module")
def closed_loop():
    env = make_env(
        "l1", action_repeat=1, init_joint_noise=0.0, init_vel_noise=0.0, **{"push.interval": (1000.0, 1000.0)}
    )  # every control step recorded
    angles = np.arange(NUM_ENVS) * 2 * np.pi / NUM_ENVS
    forces = PUSH_FORCE * np.stack([np.cos(angles), np.sin(angles), 0 * angles], -1)
    push = jax.vmap(lambda f: pushes.scheduled_push(PUSH_TIME, f, env.config.push, env.dt))(jnp.asarray(forces))
    n_steps = int(round(SIM_SECONDS / env.dt))
    zeros = jnp.zeros(env.action_size)

    def rollout(key, push):
        state = env.reset(key)
        state = state.replace(info={**state.info, "push": push})

        def body(s, _):
            s = env.step(s, zeros)
            d = s.pipeline_state
            return s, (
                d.qpos[2],
                d.qpos[:2],
                s.info["sensors"].foot_force,
                s.done,
                jnp.linalg.norm(d.xfrc_applied[env.ids.torso_body, :3]),
            )

        return jax.lax.scan(body, state, None, length=n_steps)[1]

    keys = jax.random.split(jax.random.PRNGKey(0), NUM_ENVS)
    height, xy, foot_force, done, push_norm = jax.jit(jax.vmap(rollout))(keys, push)
    settled = int(round(SETTLED / env.dt))
    return {
        "height": np.asarray(height),  # (env, T)
        "foot_force": np.asarray(foot_force),  # (env, T, 2)
        "done": np.asarray(done),
        "push_steps": np.count_nonzero(np.asarray(push_norm) > 0, axis=1),
        "push_at": np.argmax(np.asarray(push_norm) > 0, axis=1) * env.dt,
        "drift": np.linalg.norm(np.asarray(xy)[:, -1] - np.asarray(xy)[:, settled], axis=-1),
    }


def test_walks_in_place_30s_and_survives_150N_pushes_from_8_directions(closed_loop):
    r = closed_loop
    print("min pelvis height [m]:", r["height"].min(axis=1).round(3), "drift 5-30 s [m]:", r["drift"].round(3))
    np.testing.assert_array_equal(r["push_steps"], 5)  # each env got its one 25 ms push, at 2 s
    np.testing.assert_allclose(r["push_at"], PUSH_TIME, atol=1e-6)
    assert not r["done"].any(), f"fell: envs {np.nonzero(r['done'].any(axis=1))[0]}"
    assert np.all(r["height"].min(axis=1) > 0.35)
    assert np.all(r["drift"] < 0.3), r["drift"]  # walking in place: within 30 cm over the last 25 s


def test_feet_alternate_contact(closed_loop):
    contact = closed_loop["foot_force"] > CONTACT_FORCE  # (env, T, 2)
    n_steps_expected = SIM_SECONDS / float(kernel.default_params().step_time)  # 100 steps, 50 per foot
    for env, c in enumerate(contact):
        # single-support samples: exactly one foot loaded; the sequence of loaded feet must alternate R, L, R, ...
        single = c[:, 0] != c[:, 1]
        side = c[single, 1].astype(int)  # 1: left foot loaded
        runs = side[np.concatenate([[True], np.diff(side) != 0])]
        assert len(runs) >= 0.9 * n_steps_expected, f"env {env}: only {len(runs)} single-support phases"
        lift_offs = np.count_nonzero(np.diff(c.astype(int), axis=0) == -1, axis=0)
        assert np.all(lift_offs >= 0.45 * n_steps_expected), f"env {env}: lift-offs per foot {lift_offs}"
        assert np.all(lift_offs <= 0.6 * n_steps_expected), f"env {env}: chattering contacts {lift_offs}"
