"""Scenario names -> env classes: ``make_env("l1", **overrides)``.

The paper's scenarios (``l1``, ``l2``, ``t1``) and variants (``walk``, ``rotate``) are COMAN envs with dotted config
overrides (``push.force=(900, 900)``); ``toy`` is the point-mass env of ``envs.toy`` for smoke runs (its one option:
``nan_reward``)."""

from __future__ import annotations

import sys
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


def describe(name: str, options: dict[str, Any] | None = None) -> str:
    """One sentence on the scenario ``name`` with env ``options`` (flat dotted keys, as a run's ``env`` config): the
    first line of its env module's docstring, then, for the COMAN scenes, the pushes and the policy rate that its
    config gives. (For model cards: what the policy was trained on, from the env's own declaration.)"""
    if name not in _ENVS:
        raise ValueError(f"unknown scenario {name!r}; allowed: {', '.join(SCENARIOS)}")
    module = sys.modules[_ENVS[name].__module__]
    text = (module.__doc__ or name).strip().splitlines()[0].rstrip(".")
    if name == "toy":
        return text + "."
    from envs import base  # the COMAN scenes' config

    cfg = base.with_options(module.default_config(), dict(options or {}))
    push = cfg.push
    if push.enabled:
        (f_lo, f_hi), (i_lo, i_hi) = push.force, push.interval
        force = f"{f_lo:g} N" if f_lo == f_hi else f"U({f_lo:g}, {f_hi:g}) N"
        interval = f"{i_lo:g} s" if i_lo == i_hi else f"U({i_lo:g}, {i_hi:g}) s"
        pushes = f"pushes of {force} for {1000 * push.duration:g} ms at the torso every {interval}"
    else:
        pushes = "no pushes"
    rate = 1.0 / (cfg.control_dt * cfg.action_repeat)
    return f"{text}; {pushes}; the policy acts at {rate:g} Hz (the kernel and physics at {1 / cfg.control_dt:g} Hz)."
