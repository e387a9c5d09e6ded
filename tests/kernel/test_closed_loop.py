"""Closed loop on the flat scene in MJX (CPU): the kernel alone walks in place and survives pushes.

One jitted ``lax.scan`` over 30 s of simulation, vmapped over 9 envs: env 0 is never pushed; envs 1-8 get a 25 ms
push of 150 N at t = 2 s at the torso (DWYTorso), from 0, 45, ..., 315 degrees. All 9 must stay up (pelvis above
0.35 m) for the whole 30 s with the feet alternating contact; env 0 must stay close to where it started.
Sensors come from envs.sensors.read_sensors (the integrator's MJX sensor model, exact whole-body COM).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import kernel
from experiments import baseline as B

SIM_SECONDS = 30.0
PUSH_TIME = 2.0  # [s]
PUSH_FORCE = 150.0  # [N]
CONTACT_FORCE = 20.0  # [N] a foot carrying more than this is in contact


def _trace(data, sensors, kstate, targets):
    return data.qpos[2], sensors.foot_force


@pytest.fixture(scope="module")
def closed_loop():
    params = kernel.default_params()
    sim = B.load_sim("flat", params)
    cfg = B.PushConfig(duration=0.025, enabled=True)
    angles = np.arange(8) * np.pi / 4
    forces = np.concatenate([np.zeros((1, 3)), PUSH_FORCE * np.stack([np.cos(angles), np.sin(angles), 0 * angles], -1)])
    n_env = len(forces)
    keys = jax.random.split(jax.random.PRNGKey(0), n_env)
    starts = jnp.full((n_env,), PUSH_TIME, jnp.float32)
    carry = jax.vmap(lambda k, s, f: B.init_carry(sim, k, cfg, params, push_start=s, push_force=f))(
        keys, starts, jnp.asarray(forces, jnp.float32)
    )
    start_xy = np.asarray(carry.data.qpos[:, :2])
    n_steps = int(round(SIM_SECONDS / kernel.CONTROL_DT))
    rollout = jax.jit(jax.vmap(B.make_rollout(sim, cfg, n_steps, repeat_pushes=False, trace_fn=_trace),
                               in_axes=(0, None)))
    carry, (height, foot_force) = rollout(carry, params)
    return {
        "alive": np.asarray(carry.alive),
        "duration": np.asarray(carry.duration),
        "height": np.asarray(height),  # (env, T)
        "foot_force": np.asarray(foot_force),  # (env, T, 2)
        "drift": np.linalg.norm(np.asarray(carry.data.qpos[:, :2]) - start_xy, axis=-1),
    }


def test_walks_in_place_30s_and_survives_150N_pushes_from_8_directions(closed_loop):
    r = closed_loop
    print("durations [s]:", r["duration"], "min pelvis height [m]:", r["height"].min(axis=1).round(3),
          "drift [m]:", r["drift"].round(3))
    assert np.all(r["alive"]), f"fell: envs {np.nonzero(~r['alive'])[0]} after {r['duration']} s"
    assert np.all(r["height"].min(axis=1) > B.FALL_HEIGHT)
    assert np.all(r["duration"] >= SIM_SECONDS - 0.01)
    assert r["drift"][0] < 0.3  # walking in place: the unpushed robot stays within 30 cm in 30 s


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
