"""Scenario names -> env classes: ``make_env("l1", **overrides)``.

The paper's scenarios (``l1``, ``l2``, ``t1``) and variants (``walk``, ``rotate``) are COMAN envs with dotted config
overrides (``push.force=(900, 900)``); ``toy`` is the point-mass env of ``envs.toy`` for smoke runs (its one option:
``nan_reward``)."""

from __future__ import annotations

from typing import Any

from envs.base import ComanEnv
from envs.l1_flat import L1Flat
from envs.l2_uneven import L2Uneven
from envs.rotate import RotatingPlatform
from envs.t1_tilt import T1Tilt
from envs.toy import MirrorPointMass
from envs.walk import WalkForward

_ENVS = {
    "l1": L1Flat,
    "l2": L2Uneven,
    "t1": T1Tilt,
    "walk": WalkForward,
    "rotate": RotatingPlatform,
    "toy": MirrorPointMass,
}
SCENARIOS: tuple[str, ...] = tuple(_ENVS)
ROBOT_SCENARIOS: tuple[str, ...] = tuple(s for s in SCENARIOS if s != "toy")  # the COMAN scenes


def make_env(name: str, **overrides: Any) -> ComanEnv | MirrorPointMass:
    """Build the scenario ``name`` with dotted config overrides; unknown names or keys raise ValueError."""
    if name not in _ENVS:
        raise ValueError(f"unknown scenario {name!r}; allowed: {', '.join(SCENARIOS)}")
    if name == "toy":
        unknown = sorted(set(overrides) - {"nan_reward"})
        if unknown:
            raise ValueError(f"unknown toy option {unknown[0]!r}; allowed: nan_reward")
    return _ENVS[name](**overrides)
