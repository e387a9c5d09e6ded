"""PD controllers of the gait kernel: torso orientation (paper eq. 2) and DCM tracker (paper eq. 4).

Sign convention of both: ``u = -K (x_d - x)`` points along the error ``x - x_d`` for positive gains. The gait
(kernel.gait) applies ``u`` *against* the error: the commanded pelvis orientation is ``Phi_d - u_Phi`` and the
commanded COM is ``c_d - u_zeta`` (a position-controlled robot leaning or drifting forward is driven back).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp


def torso_pd(
    gains: jax.Array,
    torso_rpy: jax.Array,
    torso_gyro: jax.Array,
    rpy_des: jax.Array | None = None,
    rate_des: jax.Array | None = None,
) -> jax.Array:
    """Torso PD, paper eq. (2): ``u_Phi = -K_Phi (Phi_d - Phi)``, ``Phi = [roll, roll', pitch, pitch']``.

    Args:
      gains: (..., 4) ``K_Phi`` = (roll [-], roll rate [s], pitch [-], pitch rate [s]).
      torso_rpy: (..., 3) measured roll, pitch, yaw of the pelvis/IMU (``Sensors.torso_rpy``) [rad].
      torso_gyro: (..., 3) IMU angular velocity in the pelvis frame (``Sensors.torso_gyro``) [rad/s]; its x and y
        components are used as roll and pitch rates (small-angle approximation).
      rpy_des: (..., 2) desired (roll, pitch) [rad], default 0 (upright).
      rate_des: (..., 2) desired (roll, pitch) rates [rad/s], default 0.

    Returns:
      (..., 2) ``u_Phi`` = (roll, pitch) corrections [rad], along the error for positive gains.
    """
    angle = torso_rpy[..., :2]
    rate = torso_gyro[..., :2]
    rpy_des = jnp.zeros_like(angle) if rpy_des is None else rpy_des
    rate_des = jnp.zeros_like(rate) if rate_des is None else rate_des
    k_angle = jnp.stack([gains[..., 0], gains[..., 2]], axis=-1)
    k_rate = jnp.stack([gains[..., 1], gains[..., 3]], axis=-1)
    return -(k_angle * (rpy_des - angle) + k_rate * (rate_des - rate))


def dcm_tracker(
    gains: jax.Array,
    dcm_des: jax.Array,
    dcm_rate_des: jax.Array,
    dcm: jax.Array,
    dcm_rate: jax.Array,
) -> jax.Array:
    """DCM tracker, paper eq. (4): ``u_zeta = -K_zeta e_zeta``, ``e_zeta = [zeta_d - zeta, zeta'_d - zeta']``.

    ``zeta`` is measured from the COM position and velocity in ``Sensors`` (kernel.dcm.measured_dcm; the simulator
    passes MuJoCo's exact whole-body COM); ``zeta'`` is its filtered finite difference (kernel.gait).

    Args:
      gains: (..., 4) ``K_zeta`` = (x position [-], x rate [s], y position [-], y rate [s]).
      dcm_des, dcm: (..., 2) desired and measured DCM, world frame [m].
      dcm_rate_des, dcm_rate: (..., 2) their time derivatives [m/s].

    Returns:
      (..., 2) ``u_zeta`` horizontal COM correction [m], along the DCM error for positive gains.
    """
    k_pos = jnp.stack([gains[..., 0], gains[..., 2]], axis=-1)
    k_rate = jnp.stack([gains[..., 1], gains[..., 3]], axis=-1)
    return -(k_pos * (dcm_des - dcm) + k_rate * (dcm_rate_des - dcm_rate))


def saturate(u: jax.Array, limit: jax.Array | float) -> jax.Array:
    """Symmetric saturation ``clip(u, -limit, limit)`` (controller output limits)."""
    return jnp.clip(u, -limit, limit)
