"""Elementary rotation matrices (jnp), shared by the IK/FK and the gait's frame changes.

Convention: active rotations, ``R_x(a) @ v`` rotates the vector ``v`` by ``a`` [rad] about the x axis. Roll-pitch-yaw
``(phi, theta, psi)`` means ``R = R_z(psi) @ R_y(theta) @ R_x(phi)`` (MuJoCo/URDF extrinsic x-y-z).
Leading batch dimensions are allowed on the angles; the result has shape ``angle.shape + (3, 3)``.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp


def _stack(rows: list[list[jax.Array]]) -> jax.Array:
    return jnp.stack([jnp.stack(r, axis=-1) for r in rows], axis=-2)


def rot_x(angle: jax.Array) -> jax.Array:
    """Rotation about x by ``angle`` [rad]; (...,) -> (..., 3, 3)."""
    c, s = jnp.cos(angle), jnp.sin(angle)
    o, z = jnp.ones_like(c), jnp.zeros_like(c)
    return _stack([[o, z, z], [z, c, -s], [z, s, c]])


def rot_y(angle: jax.Array) -> jax.Array:
    """Rotation about y by ``angle`` [rad]; (...,) -> (..., 3, 3)."""
    c, s = jnp.cos(angle), jnp.sin(angle)
    o, z = jnp.ones_like(c), jnp.zeros_like(c)
    return _stack([[c, z, s], [z, o, z], [-s, z, c]])


def rot_z(angle: jax.Array) -> jax.Array:
    """Rotation about z by ``angle`` [rad]; (...,) -> (..., 3, 3)."""
    c, s = jnp.cos(angle), jnp.sin(angle)
    o, z = jnp.ones_like(c), jnp.zeros_like(c)
    return _stack([[c, -s, z], [s, c, z], [z, z, o]])


def rpy_to_matrix(rpy: jax.Array) -> jax.Array:
    """Roll-pitch-yaw (..., 3) [rad] -> rotation (..., 3, 3), ``R_z(yaw) R_y(pitch) R_x(roll)``."""
    return rot_z(rpy[..., 2]) @ rot_y(rpy[..., 1]) @ rot_x(rpy[..., 0])


def rotate_z_2d(vec_xy: jax.Array, angle: jax.Array) -> jax.Array:
    """Rotate horizontal vectors (..., 2) [m] by ``angle`` [rad] about the vertical axis."""
    c, s = jnp.cos(angle), jnp.sin(angle)
    x, y = vec_xy[..., 0], vec_xy[..., 1]
    return jnp.stack([c * x - s * y, s * x + c * y], axis=-1)
