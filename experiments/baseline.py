"""Kernel-only baseline: the gait kernel alone (no policy) in a scenario env, zero actions, pushes as configured.

Usage::

    python -m experiments.baseline scenario=l1 episodes=8 [max_seconds=60] [seed=0] [push_force_lo=500]
        [push_force_hi=850] [push_interval_lo=2.5] [push_interval_hi=3.0] [push_duration=0.025]

``scenario`` is any scenario env of ``envs.registry`` (``l1``, ``l2``, ``t1``, ``walk``, ``rotate``), run with zero
actions: no residuals, the kernel's default parameters. In ``l1`` (paper Section IV-A) every U(2.5, 3.0) s a 25 ms
force of U(500, 850) N is applied at the centre of mass of the torso body ``DWYTorso``, its direction uniform in the
horizontal plane; an episode ends when the pelvis drops below 0.35 m. The ``push_*`` keys override the env's push
config (scenarios with pushes: l1, l2, walk). Episodes run in parallel (vmap); the mean episode duration is printed
(the paper's kernel-only baseline: 3.47 s in L1, 1.51 s in L2, 1.87 s in T1).
"""

from __future__ import annotations

import dataclasses
import sys
import time

import jax
import numpy as np


@dataclasses.dataclass(frozen=True)
class BaselineConfig:
    scenario: str = "l1"
    episodes: int = 8
    max_seconds: float = 60.0  # [s] maximum episode length
    seed: int = 0
    push_interval_lo: float = 2.5
    push_interval_hi: float = 3.0
    push_force_lo: float = 500.0
    push_force_hi: float = 850.0
    push_duration: float = 0.025
    chunk_seconds: float = 1.0  # [s] simulated per jitted call (progress-bar granularity)


def run_baseline(cfg: BaselineConfig, progress: bool = True) -> np.ndarray:
    """Run ``cfg.episodes`` episodes of the scenario env with zero actions in parallel; returns durations [s]."""
    from envs.registry import make_env
    from ppo import evaluation

    # the push keys act only where the scenario enables pushes (l1, l2, walk); elsewhere they are inert
    env = make_env(cfg.scenario, **{"push.interval": (cfg.push_interval_lo, cfg.push_interval_hi),
                                    "push.force": (cfg.push_force_lo, cfg.push_force_hi),
                                    "push.duration": cfg.push_duration})
    chunk = max(1, int(round(cfg.chunk_seconds / env.dt)))
    max_steps = int(round(cfg.max_seconds / env.dt))
    # the same episode accounting as every evaluation (ppo.evaluation): the falling step counts
    runner = evaluation.make_runner(env, evaluation.zero_act(env), cfg.episodes, chunk)
    result = evaluation.run_episodes(runner, (), cfg.episodes, max_steps, cfg.seed, progress=progress,
                                     desc=f"baseline {cfg.scenario}")
    return np.asarray(result["length"]) * env.dt


def parse_args(argv: list[str]) -> BaselineConfig:
    """Parse ``key=value`` arguments into a BaselineConfig; raises ValueError naming the bad item."""
    fields = {f.name: f for f in dataclasses.fields(BaselineConfig)}
    values = {}
    for item in argv:
        if "=" not in item:
            raise ValueError(f"bad argument {item!r}: expected key=value")
        key, val = item.split("=", 1)
        if key not in fields:
            raise ValueError(f"unknown key {key!r} (known: {', '.join(fields)})")
        typ = type(getattr(BaselineConfig(), key))
        try:
            values[key] = typ(val)
        except ValueError:
            raise ValueError(f"bad value for {key}: {val!r} (expected {typ.__name__})") from None
    cfg = BaselineConfig(**values)
    from envs.registry import SCENARIOS

    if cfg.scenario not in SCENARIOS:
        raise ValueError(f"bad value for scenario: {cfg.scenario!r} (expected one of {', '.join(SCENARIOS)})")
    if cfg.episodes < 1 or cfg.max_seconds <= 0 or cfg.chunk_seconds <= 0:
        raise ValueError("episodes, max_seconds and chunk_seconds must be positive")
    if cfg.push_force_lo > cfg.push_force_hi or cfg.push_interval_lo > cfg.push_interval_hi:
        raise ValueError("push ranges must have lo <= hi")
    return cfg


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    try:
        cfg = parse_args(argv)
    except ValueError as err:
        print(f"experiments.baseline: {err}", file=sys.stderr)
        return 2
    t0 = time.time()
    durations = run_baseline(cfg)
    print(f"device: {jax.devices()[0].device_kind}; scenario {cfg.scenario}; {cfg.episodes} episodes; "
          f"max {cfg.max_seconds:g} s; wall {time.time() - t0:.1f} s")
    print("episode durations [s]: " + " ".join(f"{d:.2f}" for d in durations))
    print(f"mean episode duration: {durations.mean():.2f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
