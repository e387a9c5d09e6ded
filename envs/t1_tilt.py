"""T1 (paper Section IV-C): walking in place on a cylindrical platform that tilts erratically about x and y.

Each of the two actuators follows ``r + c``, clipped to +-15 deg:

* ``r`` [deg], the random part: waypoints drawn U(-8, 8) deg every ``tilt_period`` s (1.0 s), linearly interpolated
  between them (a continuous, piecewise-linear target: the platform moves erratically but never jumps);
* ``c = 0.35 deg/cm x P``, the correcting part, with P the robot's (pelvis) position on the *other* axis in cm:
  the x-axis actuator uses y, the y-axis actuator uses x. Signs raise the side the robot stands on, so gravity
  pulls it back towards the centre (about x: +angle raises +y; about y: -angle raises +x).

Both are updated at every control step (200 Hz). Pushes are off by default (the paper's T1 has none).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
from ml_collections import config_dict

from envs import base

MAX_TILT_DEG = 15.0


def default_config() -> config_dict.ConfigDict:
    cfg = base.default_config()
    cfg.scene = "tilt"
    cfg.push.enabled = False
    cfg.tilt_random_deg = 8.0  # r ~ U(-8, 8) deg
    cfg.tilt_period = 1.0  # [s] between random waypoints
    cfg.tilt_correction = 0.35  # [deg per cm] of the robot's offset on the other axis
    return cfg


def tilt_targets(random_deg: jax.Array, pelvis_xy: jax.Array, gain: float) -> jax.Array:
    """(2,) targets [rad] of the (x-axis, y-axis) actuators from the random part [deg] and the pelvis (x, y) [m]."""
    correction = gain * 100.0 * jnp.stack([pelvis_xy[1], -pelvis_xy[0]])  # [deg]
    return jnp.deg2rad(jnp.clip(random_deg + correction, -MAX_TILT_DEG, MAX_TILT_DEG))


class T1Tilt(base.ComanEnv):
    def __init__(self, config: config_dict.ConfigDict | None = None, **overrides):
        super().__init__(config if config is not None else default_config(), **overrides)
        self._period_steps = int(round(self.config.tilt_period / self.control_dt))

    def _draw(self, rng):
        a = self.config.tilt_random_deg
        return jax.random.uniform(rng, (2,), minval=-a, maxval=a)

    def _scene_reset(self, rng, qpos):
        k0, k1 = jax.random.split(rng)
        # the first segment starts level, so that every episode begins on a flat platform
        return qpos, {"from": jnp.zeros(2), "to": self._draw(k1)}

    def _scene_ctrl(self, rng, scene, data, step):
        k = step % self._period_steps
        new_segment = (k == 0) & (step > 0)
        frm = jnp.where(new_segment, scene["to"], scene["from"])
        to = jnp.where(new_segment, self._draw(rng), scene["to"])
        random_deg = frm + (to - frm) * (k / self._period_steps)
        ctrl = tilt_targets(random_deg, data.qpos[0:2], self.config.tilt_correction)
        return ctrl, {"from": frm, "to": to}
