"""L1 (paper Section IV-A): walking in place on flat ground.

The push schedule is ``envs.pushes.default_push_config``: every U(2.5, 3.0) s, U(500, 850) N for 25 ms.
"""

from __future__ import annotations

from ml_collections import config_dict

from envs import base


def default_config() -> config_dict.ConfigDict:
    cfg = base.default_config()
    cfg.scene = "flat"
    return cfg


class L1Flat(base.ComanEnv):
    def __init__(self, config: config_dict.ConfigDict | None = None, **overrides):
        super().__init__(config if config is not None else default_config(), **overrides)
