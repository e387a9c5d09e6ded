"""Scenario names -> env classes: ``make_env("l1", **overrides)``."""

from __future__ import annotations

from typing import Any

from envs.base import ComanEnv
from envs.l1_flat import L1Flat
from envs.l2_uneven import L2Uneven
from envs.rotate import RotatingPlatform
from envs.t1_tilt import T1Tilt
from envs.walk import WalkForward

_ENVS = {"l1": L1Flat, "l2": L2Uneven, "t1": T1Tilt, "walk": WalkForward, "rotate": RotatingPlatform}
SCENARIOS: tuple[str, ...] = tuple(_ENVS)


def make_env(name: str, **overrides: Any) -> ComanEnv:
    """Build the scenario ``name`` with dotted config overrides; unknown names or keys raise ValueError."""
    if name not in _ENVS:
        raise ValueError(f"unknown scenario {name!r}; allowed: {', '.join(SCENARIOS)}")
    return _ENVS[name](**overrides)
