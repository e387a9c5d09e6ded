"""Sensor interface between a simulator (``envs/``) and the gait kernel.

The kernel never reads simulator state directly: ``envs.sensors.measure`` fills this pytree from an
``mjx.Data``; a real robot would fill it from its IMU, joint encoders and foot F/T sensors.
Leading batch dimensions are allowed everywhere (the kernel is vmapped).
"""

from __future__ import annotations

from typing import NamedTuple

import jax


class Sensors(NamedTuple):
    """What the kernel measures each control cycle (world frame: x forward, y left, z up)."""

    torso_rpy: jax.Array  # (3,) roll, pitch, yaw of the floating base (pelvis, IMU link) [rad]
    torso_gyro: jax.Array  # (3,) angular velocity of the floating base in its own frame [rad/s]
    com_pos: jax.Array  # (3,) whole-body centre of mass, world frame [m]
    com_vel: jax.Array  # (3,) whole-body centre-of-mass velocity, world frame [m/s]
    foot_pos: jax.Array  # (2, 3) sole-frame origins [right, left], world frame [m]
    foot_force: jax.Array  # (2,) normal contact force on each sole [right, left] [N]
    joint_pos: jax.Array  # (23,) measured joint angles, order of kernel.joints.JOINT_NAMES [rad]
