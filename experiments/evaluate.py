"""Evaluate a trained policy: the deterministic policy's mean episode duration over N episodes (paper Table I).

    python -m experiments.evaluate path=runs/l1_sym0.5_seed0_... episodes=1000
    python -m experiments.evaluate path=runs/.../checkpoints/700 scenario=t1      # an L1 policy on the T1 test

``path`` is a run dir, its ``checkpoints/`` dir (latest step) or one step dir. ``scenario``, ``episode_length`` and
``env.<name>=<value>`` default to the training run's. Prints a summary and one JSON line on stdout. Bad input prints
one line to stderr and exits with code 2.
"""

from __future__ import annotations

import json
import sys
from typing import Sequence

import ml_collections

from experiments import config as cfg_lib
from experiments.config import ConfigError


def eval_defaults() -> ml_collections.ConfigDict:
    c = ml_collections.ConfigDict()
    c.path = ""
    c.episodes = 1000
    c.eval_envs = 0  # 0: min(episodes, 8 on CPU / 1000 otherwise)
    c.scenario = ""  # "": the training run's
    c.episode_length = 0  # 0: the training run's
    c.seed = 0
    c.env = ml_collections.ConfigDict()
    return c


def main(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if any(a in ("-h", "--help") for a in argv):
        print(__doc__)
        return 0
    try:
        args = cfg_lib.apply_overrides(eval_defaults(), cfg_lib.split_args(argv))
        if not args.path:
            raise ConfigError("path=<run dir or checkpoint> is required")
        if args.episodes < 1 or args.eval_envs < 0 or args.episode_length < 0:
            raise ConfigError("episodes must be >= 1, eval_envs and episode_length >= 0")
        from ppo import checkpoint as ckpt_lib

        try:
            policy, normalizer, meta = ckpt_lib.load_policy(args.path)
        except FileNotFoundError as e:
            raise ConfigError(str(e)) from None
        train_cfg = meta["config"]
        scenario = args.scenario or train_cfg["scenario"]
        env_overrides = {**train_cfg.get("env", {}), **args.env.to_dict()} if not args.scenario else args.env.to_dict()
        registry = cfg_lib.load_registry()
        if scenario not in registry.SCENARIOS:
            raise ConfigError(f"scenario={scenario!r} is unknown; allowed: {', '.join(registry.SCENARIOS)}")
        try:
            env = registry.make_env(scenario, **env_overrides)
        except (TypeError, ValueError, KeyError) as e:
            raise ConfigError(f"make_env({scenario!r}) rejected {env_overrides}: {str(e).splitlines()[0]}") from None
    except ConfigError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2

    import jax
    import numpy as np

    from ppo import evaluation
    from ppo import networks as nets

    episode_length = args.episode_length or int(train_cfg["episode_length"])
    num_envs = args.eval_envs or min(args.episodes, 8 if jax.default_backend() == "cpu" else 1000)
    networks = nets.make_networks(int(meta["action_size"]), tuple(train_cfg["hidden_sizes"]), None,
                                  train_cfg["activation"], float(train_cfg["init_std"]))
    evaluator = evaluation.make_evaluator(env, networks, episode_length, num_envs, float(train_cfg["obs_clip"]))
    result = evaluation.evaluate_episodes(evaluator, policy, normalizer, args.episodes, num_envs, args.seed)
    dt = getattr(env, "dt", None)
    lengths = result["length"]
    summary = {
        "path": str(args.path), "scenario": scenario, "iteration": meta.get("iteration"),
        "env_steps": meta.get("env_steps"), "episodes": int(lengths.shape[0]), "episode_length_cap": episode_length,
        "mean_episode_length": float(np.mean(lengths)), "std_episode_length": float(np.std(lengths)),
        "truncated_fraction": float(np.mean(lengths >= episode_length)),
        "mean_return": float(np.mean(result["return"])),
    }
    if dt is not None:
        summary["mean_episode_duration_s"] = summary["mean_episode_length"] * float(dt)
        summary["std_episode_duration_s"] = summary["std_episode_length"] * float(dt)
    if "metric/nni" in result:
        summary["nni"] = float(np.mean(result["metric/nni"]))
    dur = (f"{summary['mean_episode_duration_s']:.3f} s" if dt is not None
           else f"{summary['mean_episode_length']:.1f} steps")
    print(f"{scenario}: deterministic policy, {summary['episodes']} episodes: mean episode duration {dur} "
          f"({100 * summary['truncated_fraction']:.0f}% reached the {episode_length}-step cap)")
    print(json.dumps(summary))
    return 0


if __name__ == "__main__":
    sys.exit(main())
