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

import ml_collections
import numpy as np

from experiments.common import cli, options
from experiments.common.run_config import ConfigError
from ppo.settings import choice, setting


@dataclasses.dataclass(frozen=True)
class Options:
    scenario: str = setting("l1", choice(options.ROBOT), "the scenario")
    episodes: int = options.episodes(8)
    max_seconds: float = options.max_seconds(60.0)
    seed: int = options.seed()
    push_interval_lo: float = setting(2.5, options.NON_NEGATIVE, "shortest time between pushes [s]")
    push_interval_hi: float = setting(3.0, options.NON_NEGATIVE, "longest time between pushes [s] (>= the shortest)")
    push_force_lo: float = setting(500.0, options.NON_NEGATIVE, "smallest push force [N]")
    push_force_hi: float = setting(850.0, options.NON_NEGATIVE, "largest push force [N] (>= the smallest)")
    push_duration: float = setting(0.025, options.POSITIVE, "push duration [s]")
    chunk_seconds: float = options.chunk_seconds()
    progress: bool = options.progress()


def defaults():
    return options.defaults(Options)


def run_baseline(cfg: ml_collections.ConfigDict, progress: bool = True) -> np.ndarray:
    """Run ``cfg.episodes`` episodes of the scenario env with zero actions in parallel; returns durations [s]."""
    from envs.registry import make_env
    from ppo import evaluation

    # the push keys act only where the scenario enables pushes (l1, l2, walk); elsewhere they are inert
    env = make_env(
        cfg.scenario,
        **{
            "push.interval": (cfg.push_interval_lo, cfg.push_interval_hi),
            "push.force": (cfg.push_force_lo, cfg.push_force_hi),
            "push.duration": cfg.push_duration,
        },
    )
    chunk = max(1, int(round(cfg.chunk_seconds / env.dt)))
    max_steps = int(round(cfg.max_seconds / env.dt))
    # the same episode accounting as every evaluation (ppo.evaluation): the falling step counts
    player = evaluation.make_player(env, evaluation.zero_act(env), cfg.episodes, chunk)
    result = evaluation.run_episodes(
        player, (), cfg.episodes, max_steps, cfg.seed, progress=progress, desc=f"baseline {cfg.scenario}"
    )
    return np.asarray(result["length"]) * env.dt


def prepare(args: ml_collections.ConfigDict) -> None:
    if args.push_force_lo > args.push_force_hi or args.push_interval_lo > args.push_interval_hi:
        raise ConfigError(
            "push ranges must have lo <= hi (push_force_lo <= push_force_hi, push_interval_lo <= push_interval_hi)"
        )


def execute(args: ml_collections.ConfigDict, _) -> int:
    import jax

    t0 = time.time()
    durations = run_baseline(args, progress=args.progress)
    print(
        f"device: {jax.devices()[0].device_kind}; scenario {args.scenario}; {args.episodes} episodes; "
        f"max {args.max_seconds:g} s; wall {time.time() - t0:.1f} s"
    )
    print("episode durations [s]: " + " ".join(f"{d:.2f}" for d in durations))
    print(f"mean episode duration: {durations.mean():.2f} s")
    return 0


def main(argv: list[str] | None = None) -> int:
    return cli.run(__doc__, Options, prepare, execute, argv)


if __name__ == "__main__":
    sys.exit(main())
