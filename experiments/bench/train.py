"""Full-training throughput on one device: this repo's PPO against Brax PPO on the same env, matched settings.

    python -m experiments.bench.train                                  # l1, 1024/4096/8192/16384 envs
    python -m experiments.bench.train envs=8 iters=2 scenario=toy   # CPU smoke check (the point-mass env of envs.toy)

Throughput counts everything a training iteration does (rollout, GAE, all epochs of minibatch updates, normaliser
update): env steps per second of wall time after compilation, measured over ``iters`` iterations in one host call.
Brax PPO (``brax.training.agents.ppo.train``) gets the same num_envs, unroll_length, minibatch size
(``batch_size * num_minibatches = num_envs``, so one unroll per env per iteration), num_minibatches, epochs
(``num_updates_per_batch``), network sizes, observation normalisation; its figure is from its own per-epoch
``training/walltime``:
4 epochs of ``iters`` iterations, the faster of the last two timed (under jax 0.10 brax 0.14.2 compiles in both of
its first two epochs; their excess over the timed epoch is reported as its compile time). Brax has
no augmentation, so ``sym_ratio = 0`` is the matched row; ``sym_ratio > 0`` rows show the cost of mirrored samples.
Brax's auto-reset reuses each env's first state; ours takes a pooled reset state redrawn every ``reset_refresh``
(16) steps (one batched ``reset`` per 16 steps), so env-side work is close but not identical.

Beside each of our rows: the rollout-only throughput of the same trainer (``bench_rollout``: the env stack, kernel and
policy inference of ``iters`` rollouts, no update), the training figure as a fraction of it, and the learner's
share of the iteration time (1 - training / rollout-only). Both are medians of ``REPS`` calls from the same states
(physics cost depends on the state: MJX's solver stops at its tolerance). Our compile of the training chunk is split
into tracing + lowering (``trace``) and XLA's compile (``xla``); ``init_s``, the jitted ``init`` (a reset of every env
and the normaliser's seed), is shown apart, as Brax's figure (the excess of its first two epochs) has no reset.
"""

from __future__ import annotations

import dataclasses
import functools
import json
import sys
import time
from typing import Any

import jax

from envs.base import default_config as env_defaults
from envs.registry import SCENARIOS
from experiments.common import brax_compat, cli, options
from ppo.config import PPOConfig, RunOptions
from ppo.settings import boolean, choice, int_list, ints, like, setting
from ppo.symmetry import SYM_RATIO


def load_env(scenario: str, action_repeat: int = 1):
    """The scenario's env, a COMAN scenario acting every ``action_repeat`` control steps (``toy``: the point-mass env
    of ``envs.toy``, for a smoke run in seconds; it has no action repeat)."""
    from envs import registry

    robot = scenario in registry.ROBOT_SCENARIOS
    return registry.make_env(scenario, **({"action_repeat": action_repeat} if robot else {}))


REPS = 3  # timed calls of ``iters`` iterations each; the median is reported (single calls varied by 10-20 % on CPU)


def bench_ours(env, num_envs: int, args, sym_ratio: float) -> dict:
    import statistics

    import jax.numpy as jnp

    from ppo.trainer import make_train

    config = PPOConfig(
        num_envs=num_envs,
        unroll_length=args.unroll,
        num_minibatches=args.num_minibatches,
        num_epochs=args.num_epochs,
        total_steps=10**9,
        sym_ratio=sym_ratio,
        episode_length=args.episode_length,
    )
    trainer = make_train(env, config, devices=jax.devices()[:1])
    t0 = time.perf_counter()
    state, env_state = trainer.init(0)
    jax.block_until_ready(env_state)
    init_s = time.perf_counter() - t0
    compile_s = trainer.compile(args.iters, state, env_state)
    state, env_state, _ = trainer.train(state, env_state, args.iters)  # warm-up (first execution)
    jax.block_until_ready(state)
    # the rollout-only ceiling starts from the same states
    start: tuple[Any, Any] = jax.tree.map(jnp.copy, (state, env_state))
    walls, skips = [], 0
    for _ in range(REPS):
        t0 = time.perf_counter()
        state, env_state, metrics = trainer.train(state, env_state, args.iters)
        jax.block_until_ready((state, metrics))
        walls.append(time.perf_counter() - t0)
        skips += int(jax.device_get(metrics["nan_skips"]).sum())
    wall = statistics.median(walls)
    steps = args.iters * config.steps_per_iteration
    rollout_sps = bench_rollout(trainer, *start, args.iters)
    return {
        "impl": "ours",
        "sym_ratio": sym_ratio,
        "num_envs": num_envs,
        "compile_s": compile_s,
        "init_s": init_s,
        **trainer.compile_times,
        "steps_per_s": steps / wall,
        "ms_per_iter": 1e3 * wall / args.iters,
        "nan_skips": skips,
        "rollout_steps_per_s": rollout_sps,
        "learner_share": 1.0 - steps / wall / rollout_sps,
    }  # of the iteration time


def bench_rollout(trainer, state, env_state, iters: int) -> float:
    """Env steps per second of the rollout alone (``Trainer.rollout_only_fn``: env, gait kernel, policy inference
    and sampling; no GAE, no update; run like ``train``), from the same states as the timed training calls, env
    state chained over ``REPS`` calls like training's (median): the ceiling of the training loop."""
    import statistics

    import jax.numpy as jnp

    run = trainer.rollout_only_fn(iters)
    jax.block_until_ready(run(state, jax.tree.map(jnp.copy, env_state)))  # compile and warm up
    walls = []
    for _ in range(REPS):
        t0 = time.perf_counter()
        env_state, reward = run(state, env_state)
        jax.block_until_ready(reward)
        walls.append(time.perf_counter() - t0)
    return iters * trainer.config.steps_per_iteration / statistics.median(walls)


BRAX_EPOCHS = 4  # training epochs of ``iters`` iterations each; the steadier of the last two is timed


def bench_brax(env, num_envs: int, args) -> dict:
    brax_compat.install()
    from brax.training.agents.ppo import networks as brax_networks
    from brax.training.agents.ppo import train as brax_ppo

    from envs.wrappers import episode_steps

    epochs_seen: list[dict] = []
    steps_per_iter = num_envs * args.unroll
    factory = functools.partial(
        brax_networks.make_ppo_networks, policy_hidden_layer_sizes=(64, 64), value_hidden_layer_sizes=(64, 64)
    )
    t0 = time.perf_counter()
    brax_ppo.train(
        environment=env,
        num_timesteps=BRAX_EPOCHS * args.iters * steps_per_iter,
        max_devices_per_host=1,
        num_envs=num_envs,
        episode_length=episode_steps(env, args.episode_length),  # Brax counts env steps, ours control steps
        unroll_length=args.unroll,
        batch_size=num_envs // args.num_minibatches,
        num_minibatches=args.num_minibatches,
        num_updates_per_batch=args.num_epochs,
        learning_rate=3e-4,
        entropy_cost=0.0,
        discounting=0.99,
        gae_lambda=0.95,
        clipping_epsilon=0.2,
        max_grad_norm=1.0,
        normalize_observations=True,
        network_factory=factory,
        num_evals=BRAX_EPOCHS + 1,
        run_evals=False,
        num_eval_envs=num_envs,
        seed=0,
        progress_fn=lambda step, metrics: epochs_seen.append(
            {k: float(v) for k, v in metrics.items() if k.startswith("training/")}
        ),
    )
    total = time.perf_counter() - t0
    walltimes = [0.0] + [e["training/walltime"] for e in epochs_seen]
    epoch_s = [b - a for a, b in zip(walltimes[:-1], walltimes[1:])]
    steady_s = min(epoch_s[-2:])  # brax 0.14.2 under jax 0.10 traces its epoch twice: epochs 1 and 2 compile
    return {
        "impl": "brax",
        "sym_ratio": 0.0,
        "num_envs": num_envs,
        "compile_s": max(sum(epoch_s[:2]) - 2 * steady_s, 0.0),
        "steps_per_s": args.iters * steps_per_iter / steady_s,
        "ms_per_iter": 1e3 * steady_s / args.iters,
        "total_s": total,
    }


@dataclasses.dataclass(frozen=True)
class Options:
    scenario: str = setting("l1", choice(SCENARIOS), "the scenario")
    envs: tuple[int, ...] = setting((1024, 4096, 8192, 16384), int_list(1), "num_envs of each row")
    iters: int = setting(5, ints(1), "timed iterations per call")
    unroll: int = like(PPOConfig, "unroll_length", PPOConfig().unroll_length)
    action_repeat: int = setting(
        int(env_defaults().action_repeat), ints(1), "control steps per policy step (1: the paper's 200 Hz)"
    )
    num_minibatches: int = like(PPOConfig, "num_minibatches", PPOConfig().num_minibatches)
    num_epochs: int = like(PPOConfig, "num_epochs", PPOConfig().num_epochs)
    # the benchmark's protocol (docs/benchmarks.md): 5 s episodes, so resets are timed too
    episode_length: int = like(PPOConfig, "episode_length", 1000)
    sym_ratio: float = setting(
        PPOConfig().sym_ratio, SYM_RATIO, "also time ours with this ratio (0: only the sym 0 row)"
    )
    brax: bool = setting(True, boolean(), "Brax PPO in the same call")
    matmul_precision: str = like(RunOptions, "matmul_precision", RunOptions().matmul_precision)


def defaults():
    return options.defaults(Options)


def prepare(args):
    env_counts = tuple(args.envs)
    bad = [n for n in env_counts if n % args.num_minibatches]
    if bad:
        raise cli.ConfigError(f"num_minibatches={args.num_minibatches} does not divide envs={bad[0]}")
    return env_counts


def execute(args, env_counts) -> int:
    jax.config.update("jax_default_matmul_precision", args.matmul_precision)
    env = load_env(args.scenario, args.action_repeat)
    device = jax.devices()[0]
    print(
        f"device: {device.device_kind} ({jax.default_backend()}), scenario {args.scenario}, "
        f"action repeat {getattr(env, 'action_repeat', 1)}, unroll {args.unroll}, "
        f"{args.num_minibatches} minibatches, {args.num_epochs} epochs, {args.iters} timed iterations, "
        f"matmul precision {args.matmul_precision}",
        file=sys.stderr,
    )
    rows = []
    for n in env_counts:
        runs = [lambda: bench_ours(env, n, args, 0.0)]
        if args.sym_ratio > 0:
            runs.append(lambda: bench_ours(env, n, args, args.sym_ratio))
        if args.brax:
            runs.append(lambda: bench_brax(env, n, args))
        for run in runs:
            try:
                rows.append(run())
            except Exception as e:  # noqa: BLE001 -- report the failing peer/size, keep the other rows
                print(
                    f"FAILED at num_envs={n}: {type(e).__name__}: {str(e).splitlines()[0] if str(e) else ''}",
                    file=sys.stderr,
                    flush=True,
                )
                continue
            print(json.dumps(rows[-1]), flush=True)
    header = (
        f"{'impl':<6}{'sym':>6}{'envs':>8}{'init_s':>8}{'compile_s':>11}{'(trace':>8}{'xla)':>7}"
        f"{'env steps/s':>14}{'ms/iter':>10}"
        f"{'rollout-only steps/s':>22}{'of rollout':>12}{'learner share':>15}"
    )
    print(header)
    print("-" * len(header))
    for r in rows:
        ceiling = r.get("rollout_steps_per_s")
        extra = (
            f"{ceiling:>22,.0f}{r['steps_per_s'] / ceiling:>12.0%}{r['learner_share']:>15.0%}"
            if ceiling
            else f"{'':>22}{'':>12}{'':>15}"
        )
        split = f"{r['trace_s']:>8.1f}{r['xla_s']:>7.1f}" if "trace_s" in r else f"{'':>8}{'':>7}"
        init = f"{r['init_s']:>8.1f}" if "init_s" in r else f"{'':>8}"
        print(
            f"{r['impl']:<6}{r['sym_ratio']:>6.3g}{r['num_envs']:>8}"
            + init
            + f"{r['compile_s']:>11.1f}"
            + split
            + f"{r['steps_per_s']:>14,.0f}{r['ms_per_iter']:>10.1f}"
            + extra
        )
    return 0


def main(argv: list[str] | None = None) -> int:
    return cli.run(__doc__, Options, prepare, execute, argv)


if __name__ == "__main__":
    sys.exit(main())
