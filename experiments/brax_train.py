"""Brax PPO (``brax.training.agents.ppo``) on this project's envs with MuJoCo Playground's humanoid settings, saved so
that every command that takes a run plays it: the peer our trainer is measured against (issue: Brax PPO on the same
env, budget and protocol).

    python -m experiments.brax_train scenario=l1 run_dir=runs/brax_l1       # on a GPU: 50M control steps
    python -m experiments.evaluate path=runs/brax_l1 episodes=256 eval_envs=256 max_seconds=300 seed=1000
    python -m experiments.brax_train scenario=toy                            # a CPU smoke run (sizes scaled down)

The defaults are MuJoCo Playground's Brax PPO settings for its humanoids (``mujoco_playground/config/
locomotion_params.py``: T1JoystickFlatTerrain and BerkeleyHumanoidJoystickFlatTerrain): 8192 envs x 20 steps, 32
minibatches of 256 x 20, 4 epochs, discount 0.97, learning rate 3e-4, entropy 0.005, clip 0.2, gradient norm 1,
observation normalisation, 512-256-128 swish networks for the policy and the value, Brax's tanh-squashed Gaussian.
The budget and the episodes are ours: ``num_timesteps`` counts the env's policy steps (12.5M at its 50 Hz are the
paper's 50M control steps; Brax rounds up to whole epochs: 13.1M at the defaults), training episodes last 20 s.
Where it differs from Playground, and why:

* the env runs under this project's training wrappers (``envs.wrappers.wrap_for_training``, as our trainer does):
  Brax's own auto-reset puts back only the physics and the observation, so after a fall a COMAN env would go on with
  the fallen episode's gait-kernel state, step count and push schedule (Playground's envs have a wrapper of their
  own for this);
* no env is reset at an epoch's start (``num_resets_per_eval=0``; T1's 1 resets them all): at our budget an epoch is
  16 x 20 policy steps (6.4 s), shorter than an episode;
* the critic sees the policy's observations (T1's sees a privileged state, which our envs do not give Brax).

Brax has no symmetric augmentation: its runs are the paper's Asym. On a CPU the sizes shrink to a smoke run. A run's
checkpoints are Brax's pickles: load only runs you trust.

Writes ``run_dir/config.json`` (``trainer: brax``, the scenario and its env options, these settings),
``run_dir/metrics.csv`` (one row per epoch: env steps, control steps, wall-clock, steps per second, Brax's training
metrics) and ``run_dir/checkpoints/<env steps>/brax_params.pkl`` (normaliser and policy, ``brax.io.model``) at every
epoch; prints one JSON line (steps, wall-clock; with 3 epochs or more, Brax's steady steps per second and the compile
that its first two epochs hold beyond them).
"""

from __future__ import annotations

import csv
import dataclasses
import functools
import json
import math
import shutil
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import jax
import ml_collections

from envs import registry, wrappers
from experiments.common import brax_compat, brax_runs, cli, options
from experiments.common.run_config import ConfigError
from ppo.config import PPOConfig
from ppo.settings import boolean, choice, floats, int_list, ints, setting, text

POSITIVE = floats(0.0, lo_open=True)


@dataclasses.dataclass(frozen=True)
class Options:
    scenario: str = setting("l1", choice(registry.SCENARIOS), "the env Brax trains on (its default options)")
    run_dir: str = setting("", text("a new folder"), "the run's folder (empty: runs/brax_<scenario>_seed<seed>)")
    seed: int = setting(0, ints(0), "Brax's seed")
    num_timesteps: int = setting(12_500_000, ints(1), "policy steps to train (rounded up to whole epochs)")
    num_envs: int = setting(8192, ints(1), "parallel envs")
    unroll_length: int = setting(20, ints(1), "policy steps per env per unroll")
    batch_size: int = setting(256, ints(1), "envs per minibatch (one minibatch: batch_size x unroll_length samples)")
    num_minibatches: int = setting(32, ints(1), "minibatches per epoch of updates")
    num_updates_per_batch: int = setting(4, ints(1), "epochs over each batch")
    discounting: float = setting(0.97, floats(0.0, 1.0, lo_open=True), "discount per policy step")
    learning_rate: float = setting(3e-4, POSITIVE, "Adam's learning rate (constant)")
    entropy_cost: float = setting(0.005, floats(0.0), "entropy bonus")
    clipping_epsilon: float = setting(0.2, POSITIVE, "PPO's clip")
    max_grad_norm: float = setting(1.0, POSITIVE, "gradient norm clip")
    episode_length: int = setting(1000, ints(1), "training episodes' cap in policy steps (1000: 20 s at 50 Hz)")
    num_evals: int = setting(6, ints(2), "epochs + 1: a checkpoint and a metrics row after each epoch")
    policy_hidden_layer_sizes: tuple[int, ...] = setting((512, 256, 128), int_list(1), "the policy's layers")
    value_hidden_layer_sizes: tuple[int, ...] = setting((512, 256, 128), int_list(1), "the value's layers")
    brax_evals: bool = setting(False, boolean(), "Brax's own evaluation (128 envs) after each epoch, in the CSV")


# the settings that are Brax ppo.train's keyword arguments of the same name
PASSED = (
    "num_timesteps", "episode_length", "num_envs", "unroll_length", "batch_size", "num_minibatches",
    "num_updates_per_batch", "discounting", "learning_rate", "entropy_cost", "clipping_epsilon", "max_grad_norm",
    "num_evals", "seed",
)  # fmt: skip

# what a CPU runs instead (a smoke run: one compile, seconds of training)
CPU_SCALE = {
    "num_timesteps": 2 * 8 * 8 * 2,
    "num_envs": 8,
    "unroll_length": 8,
    "batch_size": 4,
    "num_minibatches": 2,
    "num_updates_per_batch": 1,
    "episode_length": 64,
    "num_evals": 4,
    "policy_hidden_layer_sizes": (32, 32),
    "value_hidden_layer_sizes": (32, 32),
}


def defaults() -> ml_collections.ConfigDict:
    values = options.defaults(Options)
    if jax.default_backend() == "cpu":
        for key, value in CPU_SCALE.items():
            values[key] = value
    return values


def prepare(args: ml_collections.ConfigDict) -> Path:
    if (args.batch_size * args.num_minibatches) % args.num_envs:
        raise ConfigError(
            f"batch_size={args.batch_size} x num_minibatches={args.num_minibatches} is not a multiple of "
            f"num_envs={args.num_envs}; allowed: a multiple (Brax's rule; Playground: 256 x 32 of 8192)"
        )
    run_dir = Path(args.run_dir or f"runs/brax_{args.scenario}_seed{args.seed}")
    cli.out_dir(str(run_dir), "run_dir")  # a file, or a folder that cannot be made, is refused here
    if run_dir.exists() and any(run_dir.iterdir()):
        raise ConfigError(f"run_dir={str(run_dir)!r} is not empty; allowed: a new folder")
    return run_dir


def execute(args: ml_collections.ConfigDict, run_dir: Path) -> int:
    env = registry.make_env(args.scenario)
    settings = {k: (list(v) if isinstance(v, tuple) else v) for k, v in args.to_dict().items()}
    config = {
        "trainer": brax_runs.TRAINER,
        **settings,
        "run_dir": str(run_dir),
        "env": env_options(env),
        "obs_size": int(env.observation_size),
        "action_size": int(env.action_size),
        "num_seeds": 1,
    }
    made = not run_dir.exists()
    run_dir.mkdir(parents=True, exist_ok=True)
    (run_dir / "config.json").write_text(json.dumps(config, indent=2) + "\n")
    reset_refresh = int(PPOConfig().reset_refresh)  # our trainer's reset pool
    control_per_step = int(config["env"].get("action_repeat", 1))  # control steps per policy step
    rows: list[dict[str, Any]] = []
    start = time.perf_counter()

    def save(step: int, make_policy, params) -> None:
        del make_policy
        brax_runs.save(run_dir / brax_runs.CHECKPOINTS / str(step), params)

    def progress(step: int, metrics: Any) -> None:
        if step == 0:  # Brax's evaluation of the untrained policy (brax_evals=true): before any epoch
            return
        wall = time.perf_counter() - start
        row = {"env_steps": int(step), "control_steps": int(step) * control_per_step, "wall_time_s": round(wall, 3)}
        row.update({k: float(v) for k, v in metrics.items() if getattr(v, "ndim", 0) == 0})
        rows.append(row)
        first = ["env_steps", "control_steps", "wall_time_s"]
        names = first + sorted({k for r in rows for k in r} - set(first))
        with (run_dir / "metrics.csv").open("w", newline="") as f:
            writer = csv.DictWriter(f, fieldnames=names)
            writer.writeheader()
            writer.writerows(rows)
        print(json.dumps({k: row[k] for k in ("env_steps", "wall_time_s")} | _brief(row)), flush=True)

    print(
        f"Brax PPO on {args.scenario}: {args.num_envs} envs x {args.unroll_length}, {args.num_minibatches} x "
        f"{args.batch_size} per minibatch, {args.num_timesteps:,} policy steps in {args.num_evals - 1} epochs; "
        f"compiling (minutes on a CPU)",
        flush=True,
    )

    def wrap(env, episode_length, action_repeat, randomization_fn=None):  # Brax's wrap_env_fn signature
        del action_repeat, randomization_fn  # the env repeats its own actions; no domain randomisation
        return wrappers.wrap_for_training(env, episode_length, reset_refresh)

    try:
        train(env, args, wrap, progress, save)
    except BaseException:
        if made and not brax_runs.steps_of(run_dir):  # nothing trained: leave no half-made run behind
            shutil.rmtree(run_dir, ignore_errors=True)
        raise
    summary = summarize(rows)
    (run_dir / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    print(json.dumps({"run_dir": str(run_dir), **summary}))
    print(f"next: python -m experiments.evaluate path={run_dir} episodes=100")
    return 0


def train(env, args: ml_collections.ConfigDict, wrap, progress, save) -> None:
    """Brax's ``ppo.train`` on ``env`` with the settings of ``args``, the wrappers of ``wrap``, its two callbacks."""
    from brax.training.agents.ppo import networks as ppo_networks
    from brax.training.agents.ppo import train as brax_ppo

    brax_compat.install()  # brax 0.14.2 on jax >= 0.10
    brax_ppo.train(
        environment=env,
        **{key: args[key] for key in PASSED},
        normalize_observations=True,
        reward_scaling=1.0,
        action_repeat=1,  # the env's own: its step is one policy step
        num_resets_per_eval=0,
        wrap_env_fn=wrap,
        run_evals=args.brax_evals,
        num_eval_envs=min(128, args.num_envs),
        max_devices_per_host=1,
        network_factory=functools.partial(
            ppo_networks.make_ppo_networks,
            policy_hidden_layer_sizes=tuple(args.policy_hidden_layer_sizes),
            value_hidden_layer_sizes=tuple(args.value_hidden_layer_sizes),
        ),
        progress_fn=progress,
        policy_params_fn=save,
    )


def env_options(env) -> dict[str, Any]:
    """The env options a player must rebuild the env with: the policy rate of a robot scenario (what
    ``experiments.common.run_config.with_policy_rate`` records for our runs)."""
    return {"action_repeat": int(env.action_repeat)} if hasattr(env, "action_repeat") else {}


def _brief(row: dict) -> dict:
    keys = ("training/sps", "eval/episode_reward", "training/policy_loss")
    return {k: round(row[k], 4) for k in keys if k in row and math.isfinite(row[k])}


def summarize(rows: list[dict]) -> dict[str, Any]:
    """Steps and wall-clock at the end; with 3 epochs or more, Brax's own steps per second of the epochs after the
    second (``training/sps``: training alone, no evaluation) and the compile time: the first two epochs' excess over
    that rate (brax 0.14.2 compiles its epoch in both of its first two calls, ``experiments.bench.train``)."""
    if not rows:
        return {}
    out: dict[str, Any] = {k: rows[-1][k] for k in ("env_steps", "control_steps", "wall_time_s")}
    if len(rows) >= 3 and all("training/sps" in r for r in rows[2:]):
        steady = float(sum(r["training/sps"] for r in rows[2:]) / len(rows[2:]))
        out["steps_per_s"] = round(steady, 1)
        out["compile_s"] = round(max(0.0, rows[1]["wall_time_s"] - rows[1]["env_steps"] / steady), 1)
    return out


def main(argv: Sequence[str] | None = None) -> int:
    return cli.run(__doc__, Options, prepare, execute, argv, defaults=defaults)


if __name__ == "__main__":
    sys.exit(main())
