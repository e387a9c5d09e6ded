"""L2 (paper Section IV-B): L1 on uneven terrain (bumps up to 0.02 m), spawned at random points of the field."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
from ml_collections import config_dict

from envs import base


def default_config() -> config_dict.ConfigDict:
    cfg = base.default_config()
    cfg.scene = "uneven"
    cfg.spawn_radius = 2.0  # [m] spawn (x, y) uniform in [-r, r]^2 (the field is 6 x 6 m)
    return cfg


class L2Uneven(base.ComanEnv):
    """Spawn height: the highest ground within 0.2 m of the spawn point, so that no sole starts inside a bump."""

    def __init__(self, config: config_dict.ConfigDict | None = None, **overrides):
        super().__init__(config if config is not None else default_config(), **overrides)
        m = self.mj_model
        hid = m.hfield("terrain").id
        n, half, amp = int(m.hfield_nrow[hid]), float(m.hfield_size[hid][0]), float(m.hfield_size[hid][2])
        heights = m.hfield_data.reshape(n, n) * amp
        w = int(np.ceil(0.2 / (2 * half / (n - 1))))
        padded = np.pad(heights, w, mode="edge")
        local_max = np.max([padded[i : i + n, j : j + n] for i in range(2 * w + 1) for j in range(2 * w + 1)], axis=0)
        self._local_max = jnp.asarray(local_max, jnp.float32)
        self._half, self._n = half, n

    def ground_height_max(self, xy: jax.Array) -> jax.Array:
        """Highest ground [m] within 0.2 m of the point (x, y) [m] (nearest heightfield sample)."""
        ij = jnp.round((xy + self._half) / (2 * self._half) * (self._n - 1)).astype(jnp.int32)
        ij = jnp.clip(ij, 0, self._n - 1)
        return self._local_max[ij[1], ij[0]]  # rows run along y

    def _scene_reset(self, rng, qpos):
        r = self.config.spawn_radius
        xy = jax.random.uniform(rng, (2,), minval=-r, maxval=r)
        qpos = qpos.at[0:2].add(xy).at[2].add(self.ground_height_max(xy) + 0.002)
        return qpos, {}
