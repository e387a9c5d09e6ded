"""quat_to_rpy against an independent implementation (scipy's intrinsic Z-Y-X Euler angles)."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from envs.sensors import quat_to_rpy


def test_quat_to_rpy_matches_scipy_zyx_euler():
    rng = np.random.default_rng(0)
    rpy = np.stack([rng.uniform(-np.pi, np.pi, 500), rng.uniform(-1.5, 1.5, 500), rng.uniform(-np.pi, np.pi, 500)], 1)
    rot = Rotation.from_euler("ZYX", rpy[:, ::-1])  # R = Rz(yaw) Ry(pitch) Rx(roll)
    quat = rot.as_quat(scalar_first=True)  # (w, x, y, z), MuJoCo's order
    got = np.asarray(quat_to_rpy(quat.astype(np.float32)))
    np.testing.assert_allclose(got, rpy, atol=2e-4)
    # a +0.1 rad roll (left side up about +x) reads +0.1 in roll and nothing else
    np.testing.assert_allclose(
        np.asarray(quat_to_rpy(Rotation.from_euler("x", 0.1).as_quat(scalar_first=True))), [0.1, 0.0, 0.0], atol=1e-6
    )


@pytest.mark.slow
def test_foot_forces_and_cop_against_c_mujoco_on_the_same_standing_state():
    """Standing still (the home posture held by the position actuators, settled 1 s in C MuJoCo): MJX's foot forces
    (through its contact API, ``foot_contacts``) agree with C MuJoCo's ``mj_contactForce`` on the same state, sum to
    the robot's weight m g, and each CoP lies inside its sole box."""
    import jax
    import mujoco
    from mujoco import mjx

    from envs.registry import make_env
    from envs.sensors import foot_contacts

    env = make_env("l1")
    m = env.mj_model
    d = mujoco.MjData(m)
    d.qpos[:] = env.home_qpos
    d.ctrl[:23] = env.home_qpos[7:30]
    for _ in range(int(round(1.0 / m.opt.timestep))):
        mujoco.mj_step(m, d)
    mujoco.mj_forward(m, d)
    weight = float(m.body_subtreemass[env.ids.root_body]) * 9.81
    c_force = np.zeros(2)
    for i in range(d.ncon):
        con, f = d.contact[i], np.zeros(6)
        mujoco.mj_contactForce(m, d, i, f)
        for side, geoms in enumerate(env.ids.foot_geoms):
            if (con.geom1 in geoms and con.geom2 in env.ids.ground_geoms) or (
                con.geom2 in geoms and con.geom1 in env.ids.ground_geoms
            ):
                c_force[side] += f[0]
    dx = jax.jit(mjx.forward)(env.mjx_model, mjx.put_data(m, d))
    force, cop = jax.jit(lambda dd: foot_contacts(env.mjx_model, dd, env.ids))(dx)
    force, cop = np.asarray(force), np.asarray(cop)
    assert abs(c_force.sum() - weight) < 0.03 * weight and abs(force.sum() - weight) < 0.03 * weight
    np.testing.assert_allclose(force, c_force, rtol=0.05)
    assert np.all(force > 0.3 * weight)  # both feet carry a share standing still
    for side, (site, box) in enumerate(zip(env.ids.sole_sites, (g[0] for g in env.ids.foot_geoms))):
        # the sole box in the sole-site frame: its centre and half extents (x, y)
        centre = d.site_xmat[site].reshape(3, 3).T @ (d.geom_xpos[box] - d.site_xpos[site])
        half = m.geom_size[box][:2]
        assert np.all(np.abs(cop[side] - centre[:2]) <= half), (side, cop[side], centre, half)


@pytest.mark.slow
def test_observation_blocks_against_a_hand_set_state():
    """reset_to from a hand-set state: joint i in obs[i], a +0.1 rad roll of the pelvis in obs[37] (pitch obs[36]
    unchanged), a 0.3 m/s world-lateral velocity in obs[30] as the pelvis-frame y velocity, the height in obs[35]."""
    import jax
    import jax.numpy as jnp

    from envs.registry import make_env

    env = make_env("l1")
    qpos = np.array(env.home_qpos, np.float32)
    offsets = 0.01 * (np.arange(23) + 1) / 23  # distinct, small, inside every joint range
    qpos[7:30] += offsets
    roll = 0.1
    qpos[3:7] = [np.cos(roll / 2), np.sin(roll / 2), 0.0, 0.0]  # a rotation about +x (w, x, y, z)
    qpos[2] += 0.2  # in the air: no contact, so the foot blocks read 0
    qvel = np.zeros(env.mj_model.nv, np.float32)
    qvel[1] = 0.3
    key = jax.random.PRNGKey(0)
    k1, k2, k3 = jax.random.split(key, 3)
    state = jax.jit(lambda q, v: env.reset_to(q, v, jnp.asarray(True), {}, k1, k2, k3))(qpos, qvel)
    obs = np.asarray(state.obs)
    np.testing.assert_allclose(obs[:23], qpos[7:30], atol=1e-6)
    np.testing.assert_allclose(obs[37], roll, atol=1e-5)
    np.testing.assert_allclose(obs[36], 0.0, atol=1e-5)
    np.testing.assert_allclose(obs[29:32], [0.0, 0.3 * np.cos(roll), -0.3 * np.sin(roll)], atol=1e-4)
    np.testing.assert_allclose(obs[35], qpos[2], atol=1e-6)
    np.testing.assert_array_equal(obs[23:29], 0.0)  # no contact: forces and CoPs 0
