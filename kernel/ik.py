"""Closed-form leg inverse kinematics and jnp forward kinematics for COMAN (paper Section II, "Inverse Kinematics").

Both legs share the chain of ``kernel.coman``: hip pitch -> hip roll -> hip yaw (axes intersecting at the hip centre),
knee pitch, ankle roll -> ankle pitch (axes intersecting at the ankle centre), sole ``ANKLE_TO_SOLE`` below the ankle.
The foot orientation is::

    R_foot = R_y(q_hs) R_x(q_hl) R_z(q_hy) R_y(q_kn) R_x(q_al) R_y(q_as)

Poses are of the sole frame (sites ``r_sole`` / ``l_sole``) relative to the pelvis (``Waist``) frame: position (3,) [m]
and rotation (3, 3). Joint vectors are (6,) [rad] in kernel.joints leg order (HipSag, HipLat, HipYaw, KneeSag, AnkLat,
AnkSag). The IK is exact (no iteration) inside the workspace; unreachable targets are clamped to it and flagged.

Precision: in float32 the round trip IK -> FK is good to about 1e-6 m / 1e-5 rad away from the stretched knee; near
full extension ``arccos`` loses digits (a float32 error of 1e-7 in the cosine is ~5e-4 rad of knee angle), so
exactness tests run in float64 (``jax.enable_x64``).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import jax
import jax.numpy as jnp

from kernel import coman
from kernel.rotations import rot_x, rot_y, rot_z

L_THIGH = coman.HIP_TO_KNEE  # [m]
L_SHANK = coman.KNEE_TO_ANKLE  # [m]
L_FOOT = coman.ANKLE_TO_SOLE  # [m]
# Hip-centre-to-ankle-centre distance bounds [m]: straight knee, and the knee's upper joint limit.
REACH_MAX = L_THIGH + L_SHANK
REACH_MIN = math.sqrt(L_THIGH**2 + L_SHANK**2 + 2 * L_THIGH * L_SHANK * math.cos(coman.RIGHT_LEG_UPPER[3]))


class LegSide(NamedTuple):
    """Static description of one leg: hip centre in the pelvis frame (3,) [m] and joint limits (6,) [rad]."""

    hip_centre: tuple[float, float, float]
    lower: tuple[float, ...]
    upper: tuple[float, ...]


RIGHT = LegSide(tuple(coman.HIP_CENTRE_RIGHT), tuple(coman.RIGHT_LEG_LOWER), tuple(coman.RIGHT_LEG_UPPER))
LEFT = LegSide(tuple(coman.HIP_CENTRE_LEFT), tuple(coman.LEFT_LEG_LOWER), tuple(coman.LEFT_LEG_UPPER))


def leg_fk(q: jax.Array, side: LegSide) -> tuple[jax.Array, jax.Array]:
    """Forward kinematics of one leg: joint angles -> sole pose in the pelvis frame.

    Args:
      q: (..., 6) joint angles [rad], leg order of kernel.joints.
      side: ``RIGHT`` or ``LEFT`` (static).

    Returns:
      (sole_pos, sole_rot):
        sole_pos: (..., 3) sole-frame origin in the pelvis frame [m].
        sole_rot: (..., 3, 3) sole-frame orientation in the pelvis frame.
    """
    dtype = q.dtype
    hip = jnp.asarray(side.hip_centre, dtype)
    down = jnp.asarray([0.0, 0.0, -1.0], dtype)
    r_thigh = rot_y(q[..., 0]) @ rot_x(q[..., 1]) @ rot_z(q[..., 2])
    knee = hip + L_THIGH * (r_thigh @ down)
    r_shank = r_thigh @ rot_y(q[..., 3])
    ankle = knee + L_SHANK * (r_shank @ down)
    r_foot = r_shank @ rot_x(q[..., 4]) @ rot_y(q[..., 5])
    sole = ankle + L_FOOT * (r_foot @ down)
    return sole, r_foot


def leg_ik(sole_pos: jax.Array, sole_rot: jax.Array, side: LegSide) -> tuple[jax.Array, jax.Array]:
    """Analytic inverse kinematics of one leg: sole pose in the pelvis frame -> 6 joint angles.

    Closed form (no iteration):

    1. ankle centre ``a = p + R e_z L_foot``; hip-to-ankle distance ``D = |h - a|``, clamped to
       ``[REACH_MIN, REACH_MAX]`` along the hip-ankle line (the workspace);
    2. knee ``q_kn = arccos((D^2 - L1^2 - L2^2) / (2 L1 L2))`` (>= 0, flexion);
    3. ``d = R^T (h - a)`` (ankle-to-hip in the foot frame) must equal ``R_y(-q_as) R_x(-q_al) (-L1 sin q_kn, 0,
       L1 cos q_kn + L2)``: ``q_as = atan2(d_z, d_x) - arccos(-L1 sin q_kn / sqrt(d_x^2 + d_z^2))``, then
       ``q_al = atan2(d_y, -sin(q_as) d_x + cos(q_as) d_z)``;
    4. hip ``R_h = R (R_y(q_kn) R_x(q_al) R_y(q_as))^T = R_y(q_hs) R_x(q_hl) R_z(q_hy)`` read as y-x-z Euler angles
       (exact for |q_hl| < pi/2, which the joint limits guarantee).

    Finally the angles are clipped to the joint limits.

    Args:
      sole_pos: (..., 3) target sole-frame origin in the pelvis frame [m].
      sole_rot: (..., 3, 3) target sole orientation in the pelvis frame.
      side: ``RIGHT`` or ``LEFT`` (static).

    Returns:
      (q, clamped):
        q: (..., 6) joint angles [rad], leg order of kernel.joints.
        clamped: (...,) bool, True where the target was outside the workspace or a joint limit was hit (then ``q``
          is the clamped solution, not an exact one).
    """
    dtype = sole_pos.dtype
    hip = jnp.asarray(side.hip_centre, dtype)
    ankle = sole_pos + L_FOOT * sole_rot[..., :, 2]
    hip_from_ankle = hip - ankle  # (..., 3) pelvis frame [m]
    dist = jnp.linalg.norm(hip_from_ankle, axis=-1)
    dist_c = jnp.clip(dist, REACH_MIN, REACH_MAX)
    out_of_reach = (dist > REACH_MAX * (1 + 1e-6)) | (dist < REACH_MIN * (1 - 1e-6))
    hip_from_ankle = hip_from_ankle * (dist_c / jnp.maximum(dist, 1e-9))[..., None]

    cos_knee = (dist_c**2 - L_THIGH**2 - L_SHANK**2) / (2 * L_THIGH * L_SHANK)
    q_kn = jnp.arccos(jnp.clip(cos_knee, -1.0, 1.0))

    d = jnp.einsum("...ji,...j->...i", sole_rot, hip_from_ankle)  # R^T (h - a), foot frame
    dx, dy, dz = d[..., 0], d[..., 1], d[..., 2]
    rho = jnp.sqrt(dx**2 + dz**2)
    arg = -L_THIGH * jnp.sin(q_kn) / jnp.maximum(rho, 1e-9)
    bad_ankle = jnp.abs(arg) > 1.0 + 1e-6
    q_as = jnp.arctan2(dz, dx) - jnp.arccos(jnp.clip(arg, -1.0, 1.0))
    q_as = jnp.arctan2(jnp.sin(q_as), jnp.cos(q_as))  # wrap to (-pi, pi]
    q_al = jnp.arctan2(dy, -jnp.sin(q_as) * dx + jnp.cos(q_as) * dz)

    r_lower = rot_y(q_kn) @ rot_x(q_al) @ rot_y(q_as)
    r_hip = sole_rot @ jnp.swapaxes(r_lower, -1, -2)
    q_hs = jnp.arctan2(r_hip[..., 0, 2], r_hip[..., 2, 2])
    q_hl = jnp.arctan2(-r_hip[..., 1, 2], jnp.sqrt(r_hip[..., 1, 0] ** 2 + r_hip[..., 1, 1] ** 2))
    q_hy = jnp.arctan2(r_hip[..., 1, 0], r_hip[..., 1, 1])

    q = jnp.stack([q_hs, q_hl, q_hy, q_kn, q_al, q_as], axis=-1)
    lower = jnp.asarray(side.lower, dtype)
    upper = jnp.asarray(side.upper, dtype)
    q_c = jnp.clip(q, lower, upper)
    clamped = out_of_reach | bad_ankle | jnp.any(q_c != q, axis=-1)
    return q_c, clamped
