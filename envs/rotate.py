"""Walking in place on a platform rotating about the vertical axis (paper: "Applicability to Walking")."""

from __future__ import annotations

import jax.numpy as jnp
from ml_collections import config_dict

from envs import base


def default_config() -> config_dict.ConfigDict:
    cfg = base.default_config()
    cfg.scene = "rotate"
    cfg.push.enabled = False
    cfg.rotation_rate = 0.3  # [rad/s] platform yaw rate (17 deg/s)
    return cfg


class RotatingPlatform(base.ComanEnv):
    def __init__(self, config: config_dict.ConfigDict | None = None, **overrides):
        super().__init__(config if config is not None else default_config(), **overrides)

    def _scene_ctrl(self, rng, scene, data, step):
        yaw = self.config.rotation_rate * self.control_dt * (step + 1).astype(jnp.float32)
        return yaw[None], scene
