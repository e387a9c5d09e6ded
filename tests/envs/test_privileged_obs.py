"""``env.privileged_obs``: the push schedule appended to the observation for the critic (envs/base.py, envs/pushes.py
``critic_features``, the layout ``envs.mirror.PRIVILEGED_BLOCKS``)."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from envs import mirror, pushes
from envs.registry import make_env
from envs.sensors import quat_to_rpy

from .conftest import NUM_ENVS, held_action_pair

pytestmark = pytest.mark.slow  # every test here compiles the robot env or the kernel loop


def test_privileged_block_is_the_push_schedule_and_the_policy_obs_are_unchanged(l1, l1_options):
    """Against the shared plain env on the same keys and held actions over 0.5 s (the env under test also holds each
    action k = 4 control steps, ``test_action_repeat.py``), with each env's first push at its own control step: the
    first 38 observations are the plain ones; the 5 appended are the time to the next onset, the time since the last
    one (or the reset), the pushing force in the heading frame [kN] and whether it acted in the env step just run."""
    env, k = l1_options.env, l1_options.env.action_repeat
    assert (env.observation_size, env.policy_observation_size) == (mirror.NUM_OBS + 5, mirror.NUM_OBS)
    assert len(env.obs_mirror_perm) == len(env.obs_mirror_sign) == env.observation_size
    keys = jax.random.split(jax.random.PRNGKey(5), NUM_ENVS)
    s1, sp = l1.reset(keys), l1_options.reset(keys)
    np.testing.assert_array_equal(sp.obs[:, :38], s1.obs)
    dt, hi = env.control_dt, env.config.push.interval[1]
    np.testing.assert_allclose(sp.obs[:, 38], np.asarray(sp.info["push"].next_onset) * dt, rtol=1e-6)  # at reset
    assert np.all((sp.obs[:, 38] >= 2.5) & (sp.obs[:, 38] <= 3.0))
    np.testing.assert_array_equal(sp.obs[:, 39:], 0.0)
    onset = jnp.arange(NUM_ENVS, dtype=jnp.int32) * 7 + 20
    (_, r1), (_, rp), ok = held_action_pair(l1, l1_options, 5, onset)
    assert ok.mean() > 0.5
    every_kth = lambda x: x[:, k - 1 :: k][ok]
    np.testing.assert_allclose(rp["obs"][..., :38][ok], every_kth(r1["obs"]), rtol=1e-4, atol=1e-3)
    priv = rp["obs"][..., 38:]  # record j: after control steps [k j, k j + k), at step index k (j + 1)
    step = k * np.arange(1, l1_options.chunk + 1)[None]
    o = np.asarray(onset)[:, None]
    before = step <= o  # the push of onset o acts in control steps [o, o + 5)
    np.testing.assert_allclose(priv[..., 0][before & ok], ((o - step) * dt)[before & ok], atol=1e-5)
    next_after = (priv[..., 0] + (step - o) * dt)[~before & ok]  # the next onset U(2.5, 3.0) s after the first
    assert next_after.size and np.all((next_after >= 2.5 - 1e-4) & (next_after <= 3.0 + 1e-4))
    since = np.where(before, np.minimum(step * dt, hi), (step - o) * dt)
    np.testing.assert_allclose(priv[..., 1][ok], since[ok], atol=1e-5)
    pushed = np.linalg.norm(r1["xfrc"], axis=-1) > 0  # [B, control steps] the force of each control step
    assert pushed.sum() == 5 * NUM_ENVS
    acted = pushed.reshape(NUM_ENVS, l1_options.chunk, k).any(-1)  # in one of the env step's k control steps
    records = np.arange(l1_options.chunk)[None]
    spans = (records >= o // k) & (records <= (o + 4) // k)  # the env steps that ran one of [o, o + 5)
    np.testing.assert_array_equal(acted, spans)  # the plain env pushed when the schedule says
    np.testing.assert_array_equal((priv[..., 4] > 0)[ok], spans[ok])
    j = (np.asarray(onset) + 4) // k + 1  # each env's first record after the push's last control step
    seen = ok[np.arange(NUM_ENVS), j]
    assert seen.mean() >= 0.5
    np.testing.assert_array_equal((priv[..., 4] > 0)[seen].sum(1), spans[seen].sum(1))  # its 2 flagged records
    yaw = np.asarray(quat_to_rpy(jnp.asarray(rp["qpos"][..., 3:7])))[np.arange(NUM_ENVS), j, 2]
    world = np.where(pushed[..., None], r1["xfrc"][..., :2], 0.0).sum(1) / 5  # [B, 2] each env's push [N]
    c, s = np.cos(yaw), np.sin(yaw)
    heading = np.stack([c * world[:, 0] + s * world[:, 1], -s * world[:, 0] + c * world[:, 1]], -1) / 1000
    np.testing.assert_allclose(priv[np.arange(NUM_ENVS), j, 2:4][seen], heading[seen], atol=5e-3)  # IMU yaw vs root's
    assert np.all(np.linalg.norm(heading, axis=-1) >= 0.5 - 1e-3)  # the push's U(500, 850) N


def test_critic_features_of_the_mirrored_schedule_are_mirrored():
    """The sagittal mirror of a push (force y and yaw inverted) gives the mirror of its features (the lateral force
    inverted, ``PRIVILEGED_SIGN``), which the env's observation mirror applies."""
    cfg, dt = pushes.default_push_config(), 0.005
    push = pushes.PushState(
        next_onset=jnp.asarray(700, jnp.int32),
        start=jnp.asarray(190, jnp.int32),
        end=jnp.asarray(195, jnp.int32),
        force=jnp.asarray([300.0, -600.0, 0.0]),
        count=jnp.asarray(1, jnp.int32),
    )
    step, yaw = jnp.asarray(193, jnp.int32), jnp.asarray(0.3)
    f = np.asarray(pushes.critic_features(push, step, yaw, cfg, dt))
    twin = push._replace(force=push.force * jnp.asarray([1.0, -1.0, 1.0]))
    g = np.asarray(pushes.critic_features(twin, step, -yaw, cfg, dt))
    np.testing.assert_allclose(g, f * mirror.PRIVILEGED_SIGN, atol=1e-6)
    assert f[3] != 0 and f[4] == 1.0 and abs(f[0] - 507 * dt) < 1e-6 and abs(f[1] - 3 * dt) < 1e-6
    # active: the push (control steps 190-194) acted in one of the ``window`` steps just run
    active = lambda at, window: float(pushes.critic_features(push, jnp.asarray(at), yaw, cfg, dt, window)[4])
    assert [active(at, 1) for at in (190, 191, 195, 196)] == [0.0, 1.0, 1.0, 0.0]
    assert [active(at, 4) for at in (190, 191, 198, 199)] == [0.0, 1.0, 1.0, 0.0]
    perm, sign = mirror.obs_tables(True)
    np.testing.assert_array_equal(perm[38:], np.arange(38, 43))
    np.testing.assert_array_equal(sign[38:], mirror.PRIVILEGED_SIGN)
    cfg.enabled = False  # no pushes: nothing to tell
    np.testing.assert_array_equal(pushes.critic_features(push, step, yaw, cfg, dt), 0.0)


def test_the_trainer_gives_the_policy_the_38_and_the_critic_all():
    from ppo.config import PPOConfig
    from ppo.trainer import make_train

    trainer = make_train(make_env("l1", privileged_obs=True), PPOConfig(num_envs=8, unroll_length=4, num_minibatches=1))
    assert (trainer.obs_size, trainer.networks.policy.input_size) == (43, 38)
    assert (
        make_train(make_env("l1"), PPOConfig(num_envs=8, unroll_length=4, num_minibatches=1)).networks.policy.input_size
        is None
    )
