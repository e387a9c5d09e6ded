"""Footstep and step-time planners (paper Section II-A, "Online Planners").

Footsteps ``f_i = [f_ix, f_iy]`` are sole-frame origins on the ground, world frame [m]. A stride is described in the
robot's heading frame (world frame rotated by the torso yaw ``psi``): each step moves the feet midpoint by
``step_length = (L_x, L_y)`` and keeps the feet ``foot_separation`` apart laterally. Support side: 0 = right foot
supports (left swings), 1 = left foot supports (right swings).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from kernel.rotations import rotate_z_2d


def swing_side_sign(support: jax.Array) -> jax.Array:
    """+1 if the swing foot is the left one (support right, ``support == 0``), -1 otherwise. support: (...,) int."""
    return jnp.where(support == 0, 1.0, -1.0)


def next_footstep(
    support_pos: jax.Array,
    support: jax.Array,
    step_length: jax.Array,
    foot_separation: jax.Array,
    heading: jax.Array,
) -> jax.Array:
    """Footstep planner: the next foothold from the stride parameters and the current support foot (Section II-A).

    ``f_{i+1} = f_i + R_z(psi) [L_x, L_y + sigma d]``, with ``sigma = +1`` when the left foot swings and ``d`` the
    foot separation. With ``L = 0`` the robot walks in place.

    Args:
      support_pos: (..., 2) current support foot ``f_i``, world frame [m].
      support: (...,) int, 0 = right support, 1 = left support.
      step_length: (..., 2) step length ``(L_x, L_y)`` in the heading frame [m].
      foot_separation: (...,) lateral distance between the feet ``d`` [m].
      heading: (...,) heading (torso yaw) ``psi`` [rad].

    Returns:
      (..., 2) next foothold ``f_{i+1}``, world frame [m].
    """
    sigma = swing_side_sign(support)
    offset = jnp.stack([step_length[..., 0], step_length[..., 1] + sigma * foot_separation], axis=-1)
    return support_pos + rotate_z_2d(offset, heading)


def plan_footsteps(
    support_pos: jax.Array,
    support: jax.Array,
    step_length: jax.Array,
    foot_separation: jax.Array,
    heading: jax.Array,
    num_steps: int,
) -> jax.Array:
    """Footstep planner over a horizon: ``num_steps`` future footholds, alternating sides (Section II-A).

    Args:
      support_pos, support, step_length, foot_separation, heading: as ``next_footstep`` (unbatched).
      num_steps: number of footholds (static).

    Returns:
      (num_steps, 2) world-frame footholds [m] (vmap it for batches).
    """

    def body(carry, _):
        pos, sup = carry
        nxt = next_footstep(pos, sup, step_length, foot_separation, heading)
        return (nxt, 1 - sup), nxt

    _, steps = jax.lax.scan(body, (support_pos, jnp.asarray(support)), None, length=num_steps)
    return steps


def step_timing(step_time: jax.Array, ds_ratio: jax.Array) -> tuple[jax.Array, jax.Array]:
    """Step-time planner: timestamps of one step from the stride duration (Section II-A, "step time planner").

    A step lasts ``T``; it starts with a double-support phase of ``ds_ratio * T`` (both feet on the ground, the swing
    foot at its lift-off pose) and ends with the swing foot landing at ``T``, when support switches.

    Args:
      step_time: (...,) stride (step) duration ``T`` [s].
      ds_ratio: (...,) double-support fraction of the step, in [0, 1).

    Returns:
      (t_lift, t_land): (...,) each, the lift-off time of the swing foot and its landing time (= T) [s].
    """
    return ds_ratio * step_time, step_time + 0.0 * ds_ratio


def support_switch(
    phase_time: jax.Array,
    step_time: jax.Array,
    support: jax.Array,
    foot_pos: jax.Array,
    control_dt: float,
) -> tuple[jax.Array, jax.Array, jax.Array, jax.Array, jax.Array]:
    """Support-foot switching at the end of a step (Section II-A): the landed swing foot becomes the support.

    The step ends at the first control cycle with ``phase_time > T - control_dt / 2`` (robust to the rounding of the
    accumulated phase); the new step starts at phase 0.

    Args:
      phase_time: (...,) time since the start of the current step [s].
      step_time: (...,) step duration ``T`` [s].
      support: (...,) int, 0 = right support, 1 = left support.
      foot_pos: (..., 2, 3) measured sole positions [right, left], world frame [m].
      control_dt: control period [s] (static).

    Returns:
      (switch, new_support, new_phase_time, support_pos, swing_pos):
        switch: (...,) bool, True when the step is over.
        new_support: (...,) int, the support side after switching.
        new_phase_time: (...,) time since the start of the (possibly new) step [s].
        support_pos: (..., 3) measured sole of the (new) support foot [m].
        swing_pos: (..., 3) measured sole of the (new) swing foot, i.e. its lift-off pose [m].
    """
    switch = phase_time > step_time - 0.5 * control_dt
    new_support = jnp.where(switch, 1 - support, support)
    new_phase_time = jnp.where(switch, jnp.zeros_like(phase_time), phase_time)
    right, left = foot_pos[..., 0, :], foot_pos[..., 1, :]
    is_left = (new_support == 1)[..., None]
    return switch, new_support, new_phase_time, jnp.where(is_left, left, right), jnp.where(is_left, right, left)
