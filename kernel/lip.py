"""Linear inverted pendulum (LIP) COM planner in closed form (paper Section II-A, "COM planner"; Kasaei et al. 2019).

The LIP with constant COM height ``c_z`` and ZMP ``p`` obeys ``c'' = omega^2 (c - p)``, ``omega = sqrt(g / c_z)``.
Over one step the ZMP stays at the support foot and the COM is solved as a boundary-value problem between the
midpoints of consecutive supports, integrated exactly with sinh/cosh (no numerical stepping). Horizontal quantities
are (..., 2) arrays in the world frame [m]; times in [s] from the start of the step.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from kernel.coman import GRAVITY


def lip_omega(com_height: jax.Array, gravity: float = GRAVITY) -> jax.Array:
    """Natural frequency of the LIP, ``omega = sqrt(g / c_z)`` [1/s] (paper, below eq. 3).

    Args:
      com_height: (...,) COM height above the support sole ``c_z`` [m], > 0.
      gravity: gravitational acceleration ``g`` [m/s^2].
    """
    return jnp.sqrt(gravity / com_height)


def lip_bvp(
    com_start: jax.Array,
    com_end: jax.Array,
    zmp: jax.Array,
    omega: jax.Array,
    t: jax.Array,
    duration: jax.Array,
) -> tuple[jax.Array, jax.Array, jax.Array]:
    """COM of the LIP as a boundary-value problem, closed form (paper Section II-A, COM planner).

    Solves ``c'' = omega^2 (c - p)`` with ``c(0) = c_0`` and ``c(T) = c_f`` for a ZMP ``p`` fixed at the support
    foot::

        c(t)   = p + [(c_f - p) sinh(omega t) + (c_0 - p) sinh(omega (T - t))] / sinh(omega T)
        c'(t)  = omega [(c_f - p) cosh(omega t) - (c_0 - p) cosh(omega (T - t))] / sinh(omega T)
        c''(t) = omega^2 (c(t) - p)

    Args:
      com_start: (..., 2) COM ``c_0`` at the start of the step, world frame [m].
      com_end: (..., 2) COM ``c_f`` at the end of the step, world frame [m].
      zmp: (..., 2) ZMP ``p`` (support-foot sole origin), world frame [m].
      omega: (...,) LIP natural frequency [1/s].
      t: (...,) time since the start of the step [s].
      duration: (...,) step duration ``T`` [s], > 0.

    Returns:
      (com, com_vel, com_acc): (..., 2) each, world frame [m], [m/s], [m/s^2].
    """
    w = jnp.asarray(omega)[..., None]
    tt = jnp.asarray(t)[..., None]
    big_t = jnp.asarray(duration)[..., None]
    a_end = com_end - zmp
    a_start = com_start - zmp
    inv_sh = 1.0 / jnp.sinh(w * big_t)
    com = zmp + (a_end * jnp.sinh(w * tt) + a_start * jnp.sinh(w * (big_t - tt))) * inv_sh
    com_vel = w * (a_end * jnp.cosh(w * tt) - a_start * jnp.cosh(w * (big_t - tt))) * inv_sh
    com_acc = w**2 * (com - zmp)
    return com, com_vel, com_acc


def dcm_of(com: jax.Array, com_vel: jax.Array, omega: jax.Array) -> jax.Array:
    """Divergent component of motion ``zeta = c + c' / omega`` [m] (paper Section II-A, DCM equation).

    Args:
      com: (..., 2) COM position [m].
      com_vel: (..., 2) COM velocity [m/s].
      omega: (...,) LIP natural frequency [1/s].
    """
    return com + com_vel / jnp.asarray(omega)[..., None]


def dcm_rate_of(com_vel: jax.Array, com_acc: jax.Array, omega: jax.Array) -> jax.Array:
    """Time derivative of the DCM, ``zeta' = c' + c'' / omega`` [m/s] (derivative of the DCM equation).

    For the LIP this equals ``omega (zeta - p)`` (second row of paper eq. 3).
    """
    return com_vel + com_acc / jnp.asarray(omega)[..., None]
