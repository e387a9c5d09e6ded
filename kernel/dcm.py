"""DCM measurement and next-step adjustment (paper Section II-A, eq. 1).

Horizontal quantities are (..., 2) world-frame arrays [m]; ``omega`` [1/s] is the LIP natural frequency.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp

from kernel.rotations import rotate_z_2d


class StepLimits(NamedTuple):
    """Kinematically feasible next footholds relative to the support foot, heading frame [m].

    ``max_length``: |forward displacement| bound; ``min_width`` / ``max_width``: bounds of the lateral displacement
    towards the swing side (``min_width`` > foot width keeps the feet from crossing or touching).
    """

    max_length: float = 0.15
    min_width: float = 0.12
    max_width: float = 0.30


def measured_dcm(com_pos: jax.Array, com_vel: jax.Array, omega: jax.Array) -> jax.Array:
    """Measured DCM ``zeta = c + c' / omega`` [m] from the COM position and velocity in ``Sensors``.

    ``com_pos`` / ``com_vel`` are ``Sensors.com_pos`` / ``Sensors.com_vel`` ((..., 3), world frame; only x, y are
    used). The simulator passes MuJoCo's exact whole-body COM and its velocity; a real robot would pass an estimate.
    """
    return com_pos[..., :2] + com_vel[..., :2] / jnp.asarray(omega)[..., None]


def next_step_eq1(
    support_pos: jax.Array, dcm: jax.Array, omega: jax.Array, step_time: jax.Array, t: jax.Array
) -> jax.Array:
    """Next footstep from the DCM as an initial-value problem, paper eq. (1).

    ``f_{i+1} = f_i + (zeta_t - f_i) exp(omega (T - t))``: where the DCM will be at the end of the step if the ZMP
    stays at the support foot ``f_i`` (the foothold that captures the DCM).

    Args:
      support_pos: (..., 2) current support foot ``f_i`` [m].
      dcm: (..., 2) DCM ``zeta_t`` at time ``t`` [m].
      omega: (...,) LIP natural frequency [1/s].
      step_time: (...,) step duration ``T`` [s].
      t: (...,) time since the step started [s].

    Returns:
      (..., 2) next support foot ``f_{i+1}`` [m] (unclamped).
    """
    gain = jnp.exp(jnp.asarray(omega) * (jnp.asarray(step_time) - jnp.asarray(t)))[..., None]
    return support_pos + (dcm - support_pos) * gain


def clamp_footstep(
    foothold: jax.Array,
    support_pos: jax.Array,
    support: jax.Array,
    heading: jax.Array,
    limits: StepLimits = StepLimits(),  # noqa: B008 (an immutable NamedTuple)
) -> jax.Array:
    """Clamp a foothold to the kinematically feasible region around the support foot (eq. 1 bounds).

    In the heading frame, relative to the support foot: forward displacement in ``[-max_length, max_length]``,
    lateral displacement towards the swing side in ``[min_width, max_width]`` (no leg crossing).

    Args:
      foothold: (..., 2) candidate next foothold, world frame [m].
      support_pos: (..., 2) support foot, world frame [m].
      support: (...,) int, 0 = right support (left foot swings to +y), 1 = left support.
      heading: (...,) torso yaw [rad].
      limits: static bounds.

    Returns:
      (..., 2) clamped foothold, world frame [m].
    """
    sigma = jnp.where(support == 0, 1.0, -1.0)
    rel = rotate_z_2d(foothold - support_pos, -heading)
    rel_x = jnp.clip(rel[..., 0], -limits.max_length, limits.max_length)
    rel_y = sigma * jnp.clip(sigma * rel[..., 1], limits.min_width, limits.max_width)
    return support_pos + rotate_z_2d(jnp.stack([rel_x, rel_y], axis=-1), heading)


def dcm_deadband(dcm_error: jax.Array, deadband: jax.Array | float) -> jax.Array:
    """Part of the DCM error ``zeta - zeta_d`` beyond +-``deadband`` per axis [m] (zero inside the band)."""
    return dcm_error - jnp.clip(dcm_error, -deadband, deadband)


def adjust_footstep(
    nominal: jax.Array,
    support_pos: jax.Array,
    dcm: jax.Array,
    dcm_des: jax.Array,
    omega: jax.Array,
    step_time: jax.Array,
    t: jax.Array,
    deadband: jax.Array | float,
) -> jax.Array:
    """Next-step adjustment with eq. (1), applied when the DCM tracker saturates.

    The nominal plan already places ``zeta_d`` consistently with the nominal foothold, so eq. (1) is applied to the
    DCM deviation: the foothold moves by ``eq1(f_i, zeta_d + e) - eq1(f_i, zeta_d) = e exp(omega (T - t))``, where
    ``e`` is the part of ``zeta - zeta_d`` that the DCM tracker cannot absorb: its saturation is modelled as a
    per-axis dead band of ``deadband`` [m] (``deadband = 0``: eq. 1 always on). Clamp the result with
    ``clamp_footstep``.

    Args:
      nominal: (..., 2) nominal next foothold (footstep planner) [m].
      support_pos: (..., 2) support foot ``f_i`` [m].
      dcm, dcm_des: (..., 2) measured and desired DCM at ``t`` [m].
      omega: (...,) LIP natural frequency [1/s].
      step_time: (...,) step duration ``T`` [s].
      t: (...,) time since the step started [s].
      deadband: (...,) or scalar, per-axis dead band [m].

    Returns:
      (..., 2) adjusted (unclamped) next foothold, world frame [m].
    """
    excess = dcm_deadband(dcm - dcm_des, deadband)
    shift = next_step_eq1(support_pos, dcm_des + excess, omega, step_time, t) - next_step_eq1(
        support_pos, dcm_des, omega, step_time, t
    )
    return nominal + shift
