"""L2 spawn on the terrain, T1 platform range and recentring, walk/rotate hooks, and Brax PPO compatibility."""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
import pytest

from envs import constants
from envs.registry import make_env
from envs.t1_tilt import MAX_TILT_DEG, tilt_targets

NUM_ENVS = 8


@pytest.mark.slow
def test_l2_spawns_on_varied_ground_within_002():
    env = make_env("l2")
    state = jax.jit(jax.vmap(env.reset))(jax.random.split(jax.random.PRNGKey(0), NUM_ENVS))
    m = env.mj_model
    hid = m.hfield("terrain").id
    n, half = int(m.hfield_nrow[hid]), float(m.hfield_size[hid][0])
    heights = m.hfield_data.reshape(n, n) * m.hfield_size[hid][2]
    assert heights.min() >= 0.0 and heights.max() <= 0.02 + 1e-9
    soles = np.asarray(state.pipeline_state.site_xpos)[:, list(env.ids.sole_sites)]  # (B, 2, 3)
    ij = np.clip(np.round((soles[..., :2] + half) / (2 * half) * (n - 1)).astype(int), 0, n - 1)
    ground = heights[ij[..., 1], ij[..., 0]]
    assert (ground >= 0).all() and (ground <= 0.02).all()
    assert (soles[..., 2] >= ground - 1e-3).all() and (soles[..., 2] <= ground + 0.025).all()
    xy = np.asarray(state.pipeline_state.qpos)[:, :2]
    assert np.ptp(xy, axis=0).min() > 0.5  # random spawn points
    assert np.ptp(ground) > 0.002  # ... on different ground


def test_tilt_correction_recentres_and_saturates():
    m = mujoco.MjModel.from_xml_path(str(constants.SCENE_XML["tilt"]))
    d = mujoco.MjData(m)
    top = m.body("platform_y").id  # (the mesh geom frame is its principal-axes frame, not the face normal)
    rng = np.random.default_rng(0)
    for p in rng.uniform(-0.6, 0.6, (20, 2)):
        ax, ay = np.asarray(tilt_targets(jnp.zeros(2), jnp.asarray(p, jnp.float32), 0.35))
        d.qpos[m.jnt_qposadr[m.joint("platform_x").id]] = ax
        d.qpos[m.jnt_qposadr[m.joint("platform_y").id]] = ay
        mujoco.mj_kinematics(m, d)
        normal = d.xmat[top].reshape(3, 3)[:, 2]
        downhill = normal[:2]  # a body on the plane slides along the normal's horizontal part
        assert downhill @ p < 0  # ... towards the centre
    big = np.asarray(tilt_targets(jnp.asarray([8.0, -8.0]), jnp.asarray([5.0, 5.0]), 0.35))
    np.testing.assert_allclose(np.abs(big), math.radians(MAX_TILT_DEG), rtol=1e-6)


@pytest.mark.slow
def test_t1_platform_stays_within_15_degrees():
    env = make_env("t1", tilt_period=0.25, action_repeat=1)  # 200 control steps (1 s)
    state = jax.jit(jax.vmap(env.reset))(jax.random.split(jax.random.PRNGKey(1), NUM_ENVS))
    m = env.mj_model
    adr = [m.jnt_qposadr[m.joint(n).id] for n in ("platform_x", "platform_y")]

    def rollout(s):
        def body(s, _):
            s = env.step(s, jnp.zeros(env.action_size))
            return s, s.pipeline_state.qpos[jnp.asarray(adr)]

        return jax.lax.scan(body, s, None, length=200)

    _, angles = jax.jit(jax.vmap(rollout))(state)
    angles = np.degrees(np.asarray(angles))
    assert np.abs(angles).max() <= MAX_TILT_DEG + 0.5
    assert np.abs(angles).max() > 2.0  # it does move
    assert np.isfinite(angles).all()


def test_walk_command_and_rotation_schedule():
    walk = make_env("walk")
    p = walk.kernel_params(jnp.zeros(12))
    np.testing.assert_allclose(p.step_length, [0.05, 0.0])  # a = 0 -> the command
    p = walk.kernel_params(jnp.ones(12))
    assert float(p.step_length[0]) > 0.05 and float(p.step_time) == pytest.approx(0.5)
    rot = make_env("rotate", rotation_rate=0.5)
    ctrl, _ = rot._scene_ctrl(None, {}, None, jnp.asarray(199))
    np.testing.assert_allclose(ctrl, [0.5 * 1.0], rtol=1e-6)  # after 200 control steps = 1 s
