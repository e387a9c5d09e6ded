"""Walking forward on flat ground with a step-length command (paper: "Applicability to Walking").

Pushed as in L1.
"""

from __future__ import annotations

from ml_collections import config_dict

from envs import base


def default_config() -> config_dict.ConfigDict:
    cfg = base.default_config()
    cfg.scene = "flat"
    cfg.step_length_command = (0.05, 0.0)  # [m] per step: 0.05 m / 0.30 s = 0.17 m/s forward
    return cfg


class WalkForward(base.ComanEnv):
    def __init__(self, config: config_dict.ConfigDict | None = None, **overrides):
        super().__init__(config if config is not None else default_config(), **overrides)
