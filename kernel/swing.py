"""Swing-leg trajectory: cubic splines from lift-off to landing (paper Section II-A, "swing leg trajectory").

Horizontal motion: one cubic ``p0 + (p1 - p0) (3 s^2 - 2 s^3)`` with zero velocity at lift-off and landing.
Vertical motion: the same cubic between the lift-off and landing heights plus a lift of ``swing_height`` made of two
cubics (rise on ``s in [0, 1/2]``, fall on ``[1/2, 1]``) with zero velocity at lift-off, apex and landing.
``s = (t - t_lift) / (t_land - t_lift)`` clipped to [0, 1]: the foot rests at ``p0`` before lift-off (double support)
and at ``p1`` after landing. Positions are world-frame sole origins [m].
"""

from __future__ import annotations

import jax
import jax.numpy as jnp


def cubic_blend(s: jax.Array) -> tuple[jax.Array, jax.Array]:
    """Cubic ``h(s) = 3 s^2 - 2 s^3`` and ``dh/ds``: h(0)=0, h(1)=1, h'(0)=h'(1)=0. s: (...,) in [0, 1]."""
    return 3.0 * s**2 - 2.0 * s**3, 6.0 * s - 6.0 * s**2


def swing_lift_profile(s: jax.Array) -> tuple[jax.Array, jax.Array]:
    """Lift profile ``b(s)`` in [0, 1] and ``db/ds``: b(0)=b(1)=0, b(1/2)=1, zero slope at 0, 1/2 and 1."""
    u = jnp.where(s < 0.5, 2.0 * s, 2.0 - 2.0 * s)
    h, dh = cubic_blend(u)
    return h, jnp.where(s < 0.5, 2.0 * dh, -2.0 * dh)


def swing_foot_trajectory(
    lift_off: jax.Array,
    landing: jax.Array,
    swing_height: jax.Array,
    t: jax.Array,
    t_lift: jax.Array,
    t_land: jax.Array,
) -> tuple[jax.Array, jax.Array]:
    """Swing-foot position and velocity at time ``t`` (cubic spline lift-off -> landing, paper Section II-A).

    Args:
      lift_off: (..., 3) sole position at lift-off, world frame [m].
      landing: (..., 3) sole position at landing, world frame [m].
      swing_height: (...,) apex height above the straight lift-off/landing line [m].
      t: (...,) time since the start of the step [s].
      t_lift, t_land: (...,) lift-off and landing times from the step-time planner [s], t_lift < t_land.

    Returns:
      (pos, vel): (..., 3) each, world frame [m], [m/s]; ``vel`` is zero at lift-off and at landing.
    """
    span = jnp.maximum(t_land - t_lift, 1e-6)
    s_raw = (t - t_lift) / span
    s = jnp.clip(s_raw, 0.0, 1.0)
    moving = ((s_raw > 0.0) & (s_raw < 1.0)).astype(lift_off.dtype)
    h, dh = cubic_blend(s)
    b, db = swing_lift_profile(s)
    pos = lift_off + (landing - lift_off) * h[..., None]
    pos = pos.at[..., 2].add(swing_height * b)
    vel = (landing - lift_off) * (dh * moving / span)[..., None]
    vel = vel.at[..., 2].add(swing_height * db * moving / span)
    return pos, vel
