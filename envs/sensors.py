"""Reading the kernel's ``Sensors`` and the paper's foot observations from an ``mjx.Data``.

MJX has no touch or force sensor for a foot sole, so the per-foot normal force and the foot-relative centre
of pressure (CoP) are computed here from the solver's contact forces: every contact between a sole box and
the ground contributes its normal force f_n at its point p, and CoP = sum(f_n p) / sum(f_n), expressed in
the sole frame (x forward, y left, origin under the ankle).
"""

from __future__ import annotations

import dataclasses
from typing import cast

import jax
import jax.numpy as jnp
import mujoco
from mujoco import mjx

from envs import constants
from kernel.types import Sensors

MIN_FORCE = 1.0  # [N] below this a foot is unloaded and its CoP is reported as 0


@dataclasses.dataclass(frozen=True)
class SceneIds:
    """Static ids of the named model elements the sensors need (derived from names once, at init)."""

    imu_site: int
    sole_sites: tuple[int, int]
    foot_geoms: tuple[tuple[int, ...], tuple[int, ...]]  # [right, left]: sole box and sole spheres
    ground_geoms: tuple[int, ...]
    root_body: int
    torso_body: int
    imu_quat_adr: int
    imu_gyro_adr: int
    imu_linvel_adr: int
    com_adr: int
    com_vel_adr: int

    @classmethod
    def from_model(cls, model: mujoco.MjModel) -> SceneIds:  # mujoco C ext, no stubs  # pyright: ignore[reportAttributeAccessIssue]
        def sensor_adr(name: str) -> int:
            return int(model.sensor_adr[model.sensor(name).id])

        grounds = tuple(
            model.geom(g).id
            for g in constants.GROUND_GEOMS
            if mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, g) >= 0  # mujoco C ext, no stubs  # pyright: ignore[reportAttributeAccessIssue]
        )
        return cls(
            imu_site=model.site(constants.IMU_SITE).id,
            sole_sites=tuple(model.site(s).id for s in constants.SOLE_SITES),
            foot_geoms=cast(
                tuple[tuple[int, ...], tuple[int, ...]],
                tuple(
                    (model.geom(box).id, *(model.geom(s).id for s in spheres))
                    for box, spheres in zip(constants.FOOT_GEOMS, constants.SOLE_SPHERES)
                ),
            ),
            ground_geoms=grounds,
            root_body=model.body(constants.ROOT_BODY).id,
            torso_body=model.body(constants.TORSO_BODY).id,
            imu_quat_adr=sensor_adr("imu_quat"),
            imu_gyro_adr=sensor_adr("imu_gyro"),
            imu_linvel_adr=sensor_adr("imu_linvel"),
            com_adr=sensor_adr("com"),
            com_vel_adr=sensor_adr("com_vel"),
        )


def quat_to_rpy(quat: jax.Array) -> jax.Array:
    """Unit quaternion (w, x, y, z) -> roll, pitch, yaw [rad] (R = Rz(yaw) Ry(pitch) Rx(roll))."""
    w, x, y, z = quat[..., 0], quat[..., 1], quat[..., 2], quat[..., 3]
    roll = jnp.arctan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    pitch = jnp.arcsin(jnp.clip(2 * (w * y - z * x), -1.0, 1.0))
    yaw = jnp.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    return jnp.stack([roll, pitch, yaw], axis=-1)


def contact_normal_forces(m: mjx.Model, d: mjx.Data) -> tuple[jax.Array, jax.Array, jax.Array, jax.Array]:
    """Normal force [N], geom ids and world point of every condim-3 contact slot of the MJX-JAX backend.

    The one place that uses MJX's private API (mujoco-mjx 3.17 has no public contact-force function): the contact
    slots ``d._impl.contact`` and ``mujoco.mjx._src.support.contact_force_dim``, the function behind MJX's own
    ``mj_contactForce``. ``tests/envs/test_sensors.py`` checks it against C MuJoCo's ``mj_contactForce``, so an MJX
    upgrade that moves either fails there. Inactive slots (distance > 0) carry zero force.

    Returns: fn [C] (>= 0), geom1 [C], geom2 [C], pos [C, 3].
    """
    # (pyright: ignore: the private API above, which mjx's types do not expose: _impl is DataJAX on the JAX backend)
    contact = d._impl.contact  # fixed-size contact slots of the JAX backend  # pyright: ignore[reportAttributeAccessIssue]
    force6, slots = mjx._src.support.contact_force_dim(m, d, 3)  # every contact of these scenes has condim 3  # pyright: ignore[reportAttributeAccessIssue]
    fn = jnp.maximum(force6[:, 0], 0.0) * (contact.dist[slots] <= 0)
    return fn, contact.geom1[slots], contact.geom2[slots], contact.pos[slots]


def foot_contacts(m: mjx.Model, d: mjx.Data, ids: SceneIds) -> tuple[jax.Array, jax.Array]:
    """Normal ground force on each sole and the sole-relative centre of pressure.

    Returns:
      force: (2,) [right, left] total normal force from the ground [N].
      cop: (2, 2) [right, left] x, y of the CoP in the sole frame [m]; 0 for an unloaded foot.
    """
    fn, g1, g2, pos = contact_normal_forces(m, d)
    ground = jnp.zeros_like(g1, dtype=bool)
    for g in ids.ground_geoms:
        ground = ground | (g1 == g) | (g2 == g)
    forces, cops = [], []
    for foot, site in zip(ids.foot_geoms, ids.sole_sites):
        on_foot = jnp.zeros_like(ground)
        for g in foot:
            on_foot = on_foot | (g1 == g) | (g2 == g)
        w = fn * (on_foot & ground)
        total = w.sum()
        p = (w[:, None] * pos).sum(0) / jnp.maximum(total, MIN_FORCE)
        local = d.site_xmat[site].T @ (p - d.site_xpos[site])
        forces.append(total)
        cops.append(jnp.where(total > MIN_FORCE, local[:2], 0.0))
    return jnp.stack(forces), jnp.stack(cops)


def measure(m: mjx.Model, d: mjx.Data, ids: SceneIds) -> tuple[Sensors, jax.Array, jax.Array]:
    """Everything the kernel and the observation read, from one forwarded ``mjx.Data``.

    Returns:
      sensors: the kernel's ``Sensors`` (IMU, MuJoCo's exact whole-body COM and its velocity, soles, joints).
      cop: (2, 2) [right, left] sole-frame centre of pressure [m].
      imu_linvel: (3,) linear velocity of the IMU site in its own (pelvis) frame [m/s].
    """
    sd = d.sensordata
    force, cop = foot_contacts(m, d, ids)
    sensors = Sensors(
        torso_rpy=quat_to_rpy(sd[ids.imu_quat_adr : ids.imu_quat_adr + 4]),
        torso_gyro=sd[ids.imu_gyro_adr : ids.imu_gyro_adr + 3],
        com_pos=sd[ids.com_adr : ids.com_adr + 3],
        com_vel=sd[ids.com_vel_adr : ids.com_vel_adr + 3],
        foot_pos=d.site_xpos[jnp.array(ids.sole_sites)],
        foot_force=force,
        joint_pos=d.qpos[constants.JOINT_QPOS],
    )
    return sensors, cop, sd[ids.imu_linvel_adr : ids.imu_linvel_adr + 3]
