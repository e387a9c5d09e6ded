"""Evaluate a trained policy: mean episode duration, NNI and MSI over N episodes (paper Table I).

    python -m experiments.evaluate path=runs/l1_sym0.5_seed0_... episodes=1000
    python -m experiments.evaluate path=runs/.../checkpoints/700 scenario=t1      # an L1 policy on the T1 test
    python -m experiments.evaluate path=runs/l1_k2 seed_index=1                   # seed 1 of a num_seeds=2 run
    python -m experiments.evaluate path=... stochastic=true                       # play the stochastic policy

``path`` is a run dir, its ``checkpoints/`` dir (latest step) or one step dir. ``scenario``, ``episode_length`` and
``env.<name>=<value>`` default to the training run's. The deterministic policy is played unless ``stochastic=true``;
MSI (paper eq. MSI) is reported both for the mean actions and for sampled ones (``ppo.evaluation``). Prints a summary
and one JSON line on stdout: mean, std and a 95 % interval (normal approximation) of the episode duration, the
fraction of episodes that reached the cap, NNI, MSI. Bad input prints one line to stderr and exits with code 2.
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
    c.seed_index = 0  # which seed of a num_seeds > 1 run
    c.stochastic = False  # play the stochastic policy instead of the deterministic one
    c.env = ml_collections.ConfigDict()
    return c


def summarize_episodes(result: dict, episode_length: int, dt: float | None) -> dict:
    """Per-episode arrays of ``ppo.evaluation.evaluate_episodes`` -> the summary numbers (means over episodes of the
    per-episode means; a 95 % interval of the mean duration, 1.96 standard errors)."""
    import numpy as np

    lengths = result["length"]
    n = int(lengths.shape[0])
    out = {
        "episodes": n, "episode_length_cap": episode_length,
        "mean_episode_length": float(np.mean(lengths)), "std_episode_length": float(np.std(lengths)),
        "truncated_fraction": float(np.mean(lengths >= episode_length)),
        "mean_return": float(np.mean(result["return"])),
    }
    if dt is not None:
        half = 1.96 * float(np.std(lengths, ddof=1)) / np.sqrt(n) if n > 1 else float("nan")
        out["mean_episode_duration_s"] = out["mean_episode_length"] * float(dt)
        out["std_episode_duration_s"] = out["std_episode_length"] * float(dt)
        out["ci95_episode_duration_s"] = [out["mean_episode_duration_s"] - half * float(dt),
                                          out["mean_episode_duration_s"] + half * float(dt)]
    for key in ("nni", "msi_deterministic", "msi_stochastic"):
        if f"metric/{key}" in result:
            out[key] = float(np.mean(result[f"metric/{key}"]))
    return out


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
        num_seeds = int(train_cfg.get("num_seeds", 1))
        if not 0 <= args.seed_index < num_seeds:
            raise ConfigError(f"seed_index={args.seed_index} is out of range; allowed: 0..{num_seeds - 1} "
                              f"(the run trained num_seeds={num_seeds})")
        if num_seeds > 1:
            import jax

            policy, normalizer = jax.tree.map(lambda x: x[args.seed_index], (policy, normalizer))
        scenario = args.scenario or train_cfg["scenario"]
        given = cfg_lib.env_overrides(args)
        env_overrides = {**cfg_lib.flatten_env(train_cfg.get("env", {})), **given} if not args.scenario else given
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
    from ppo import symmetry as sym_lib
    from ppo.train import make_networks

    episode_length = args.episode_length or int(train_cfg["episode_length"])
    num_envs = args.eval_envs or min(args.episodes, 8 if jax.default_backend() == "cpu" else 1000)
    ppo_cfg = cfg_lib.ppo_config(cfg_lib.from_saved(train_cfg))
    networks = make_networks(ppo_cfg, int(meta["action_size"]), sym_lib.symmetry_from_env(env))
    evaluator = evaluation.make_evaluator(env, networks, episode_length, num_envs, ppo_cfg.obs_clip, args.stochastic)
    result = evaluation.evaluate_episodes(evaluator, policy, normalizer, args.episodes, num_envs, args.seed)
    dt = getattr(env, "dt", None)
    summary = {"path": str(args.path), "scenario": scenario, "seed_index": args.seed_index,
               "iteration": meta.get("iteration"), "env_steps": meta.get("env_steps"),
               "policy": "stochastic" if args.stochastic else "deterministic",
               **summarize_episodes(result, episode_length, dt)}
    dur = (f"{summary['mean_episode_duration_s']:.3f} s" if dt is not None
           else f"{summary['mean_episode_length']:.1f} steps")
    msi = (f", MSI {summary['msi_deterministic']:.3f} (mean actions) / {summary['msi_stochastic']:.3f} (sampled)"
           if "msi_deterministic" in summary else "")
    print(f"{scenario}: {summary['policy']} policy, {summary['episodes']} episodes: mean episode duration {dur} "
          f"({100 * summary['truncated_fraction']:.0f}% reached the {episode_length}-step cap){msi}")
    print(json.dumps(summary))
    return 0


if __name__ == "__main__":
    sys.exit(main())
