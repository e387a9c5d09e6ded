"""Signs of the torso PD (eq. 2) and the DCM tracker (eq. 4), alone and through the gait's commanded pose."""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np

import kernel
from kernel.controllers import dcm_tracker, saturate, torso_pd
from kernel.ik import RIGHT, leg_fk


def test_torso_pd_is_eq2():
    k = jnp.asarray([0.5, 0.05, 1.0, 0.1])
    rpy = jnp.asarray([0.02, -0.03, 0.4])
    gyro = jnp.asarray([0.2, 0.5, -1.0])
    u = np.asarray(torso_pd(k, rpy, gyro))
    # u = -K (Phi_d - Phi), Phi_d = 0: roll = 0.5 * 0.02 + 0.05 * 0.2, pitch = 1.0 * -0.03 + 0.1 * 0.5
    np.testing.assert_allclose(u, [0.5 * 0.02 + 0.05 * 0.2, -0.03 + 0.05], atol=1e-7)
    # a desired state equal to the measured one gives no action
    np.testing.assert_allclose(np.asarray(torso_pd(k, rpy, gyro, rpy[:2], gyro[:2])), 0.0, atol=1e-7)


def test_dcm_tracker_is_eq4():
    k = jnp.asarray([1.0, 0.1, 2.0, 0.0])
    u = np.asarray(
        dcm_tracker(
            k, jnp.asarray([0.0, 0.0]), jnp.asarray([0.1, 0.2]), jnp.asarray([0.03, -0.01]), jnp.asarray([0.0, 0.0])
        )
    )
    # u = -K [zeta_d - zeta, zeta'_d - zeta']: x = -(1 * -0.03 + 0.1 * 0.1), y = -(2 * 0.01 + 0)
    np.testing.assert_allclose(u, [0.03 - 0.01, -0.02], atol=1e-7)
    np.testing.assert_allclose(np.asarray(saturate(jnp.asarray([0.1, -0.1, 0.01]), 0.04)), [0.04, -0.04, 0.01])


def _pelvis_in_support_foot(q):
    """Commanded pelvis pose seen from the (right) support foot: rotation and position, foot frame."""
    pos, rot = leg_fk(q[:6], RIGHT)
    rot_t = np.asarray(rot).T
    return rot_t, -rot_t @ np.asarray(pos)


def _targets(jit_step, sensors, params=None):
    params = kernel.default_params() if params is None else params
    state = kernel.init_state(sensors, phase=0.5, first_swing_left=True)  # right support, mid swing
    q, _ = jit_step(params, state, sensors)
    return np.asarray(q)


def test_gait_turns_the_pelvis_against_a_torso_lean(jit_step, make_sensors):
    """Torso pitched forward (pitch > 0) -> the commanded pelvis pitches backwards relative to the support foot;
    rolled left-down (roll < 0) -> commanded roll is positive."""
    r0, _ = _pelvis_in_support_foot(_targets(jit_step, make_sensors()))
    r_fwd, _ = _pelvis_in_support_foot(_targets(jit_step, make_sensors(rpy=(0.0, 0.05, 0.0))))
    r_roll, _ = _pelvis_in_support_foot(_targets(jit_step, make_sensors(rpy=(-0.05, 0.0, 0.0))))
    pitch = lambda r: np.arcsin(-r[2, 0])  # (R = Rz Ry Rx)
    roll = lambda r: np.arctan2(r[2, 1], r[2, 2])
    # default gains: K_pitch = 1, K_roll = 0.5 -> commanded pelvis -0.05 pitch and +0.025 roll
    np.testing.assert_allclose(pitch(r_fwd) - pitch(r0), -0.05, atol=2e-3)
    np.testing.assert_allclose(roll(r_roll) - roll(r0), 0.025, atol=2e-3)


def test_gait_moves_the_pelvis_against_a_dcm_error(jit_step, make_sensors):
    """DCM ahead of / left of the plan (COM velocity forward / left) -> commanded pelvis moves back / right."""
    _, p0 = _pelvis_in_support_foot(_targets(jit_step, make_sensors()))
    _, p_fwd = _pelvis_in_support_foot(_targets(jit_step, make_sensors(com_vel=(0.05, 0.0))))
    _, p_left = _pelvis_in_support_foot(_targets(jit_step, make_sensors(com_vel=(0.0, 0.05))))
    omega = float(kernel.lip_omega(kernel.default_params().com_height))
    de = 0.05 / omega  # DCM error [m], K_zeta position gain 1 (rate gain 0 by default)
    np.testing.assert_allclose(p_fwd[0] - p0[0], -de, atol=1e-3)
    np.testing.assert_allclose(p_left[1] - p0[1], -de, atol=1e-3)
