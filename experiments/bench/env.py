"""Env step cost (physics + gait kernel + sensors + observation) beside the raw physics of the same scene.

    python -m experiments.bench.env                      # l1, batch 4096 8192
    python -m experiments.bench.env batches=8 steps=10   # CPU smoke run
    XLA_FLAGS=... python -m experiments.bench.env batches=1024,4096 raw=false   # one XLA setting against another

For each batch: one jitted ``vmap(scan(env.step))`` over ``steps`` control steps with random actions in [-1, 1]
(so pushes, residuals and modulated parameters are all exercised), compile apart, median of ``repeats``; and in
the same process (``raw=true``) the raw ``mjx.step`` throughput of the same scene and batch
(experiments.bench.physics), converted to the same unit: one env step = control_dt / timestep physics steps. Prints a
table with the wall time of one batched step (what a latency-bound accelerator's episodes cost per step, whatever the
batch) and a checksum of the final joint positions: the same under two compiler settings means the same physics.
"""

from __future__ import annotations

import dataclasses
import os
import statistics
import sys
import time
from typing import TYPE_CHECKING, cast

import jax

from envs.registry import ROBOT_SCENARIOS, make_env
from experiments.bench import physics as bench_physics
from experiments.common import cli, options
from ppo.settings import boolean, choice, int_list, ints, setting

if TYPE_CHECKING:
    from envs.base import ComanEnv


def bench_env(scenario: str, batch: int, steps: int, repeats: int) -> dict:
    env = make_env(scenario, action_repeat=1)  # one env step = one control step (the unit of the table)
    reset = jax.jit(jax.vmap(env.reset))

    def rollout(state, key):
        def body(s, k):
            return env.step(s, jax.random.uniform(k, (env.action_size,), minval=-1.0, maxval=1.0)), None

        return jax.lax.scan(body, state, jax.random.split(key, steps))[0]

    fn = jax.jit(jax.vmap(rollout), donate_argnums=0)
    keys = jax.random.split(jax.random.PRNGKey(0), batch)
    state = jax.block_until_ready(reset(keys))
    t0 = time.perf_counter()
    compiled = fn.lower(state, keys).compile()
    compile_s = time.perf_counter() - t0
    state = jax.block_until_ready(compiled(state, keys))
    times = []
    for i in range(repeats):
        keys = jax.random.split(jax.random.PRNGKey(i + 1), batch)
        t0 = time.perf_counter()
        state = jax.block_until_ready(compiled(state, keys))
        times.append(time.perf_counter() - t0)
    t = statistics.median(times)
    checksum = float(jax.numpy.sum(jax.numpy.abs(state.pipeline_state.qpos)))  # after the warm-up and the timed calls
    robot = cast("ComanEnv", env)  # a robot scenario (Options.scenario)
    return {
        "scenario": scenario,
        "batch": batch,
        "env_steps_per_s": batch * steps / t,
        "us_per_env_step": t / (batch * steps) * 1e6,
        "ms_per_batched_step": t / steps * 1e3,
        "qpos_checksum": checksum,
        "compile_s": compile_s,
        "substeps": robot.n_substeps,
        "scene": robot.config.scene,
    }


@dataclasses.dataclass(frozen=True)
class Options:
    scenario: str = setting("l1", choice(ROBOT_SCENARIOS), "the scenario whose env step is timed")
    batches: tuple[int, ...] = setting((4096, 8192), int_list(1), "batch sizes, one row each")
    steps: int = setting(50, ints(1), "control steps per timed call")
    repeats: int = setting(3, ints(1), "timed calls per row (the median)")
    raw: bool = setting(True, boolean(), "also time the raw physics of the same scene and batch")


def defaults():
    return options.defaults(Options)


def prepare(args):
    return tuple(args.batches)


def execute(a, batches) -> int:
    rows = []
    for batch in batches:
        e = bench_env(a.scenario, batch, a.steps, a.repeats)
        if a.raw:
            ph = bench_physics.bench(e["scene"], batch, a.steps * e["substeps"], a.repeats)
            e["raw_us_per_env_step"] = e["substeps"] / ph["physics_steps_per_s"] * 1e6
        rows.append(e)
        raw = f", raw physics {1e6 / e['raw_us_per_env_step']:,.0f} env-step equivalents/s" if a.raw else ""
        print(f"  batch {batch}: env {e['env_steps_per_s']:,.0f} steps/s{raw}", flush=True)
    flags = os.environ.get("XLA_FLAGS", "")
    print(f"\nEnv step cost, scenario {a.scenario}, device: {jax.devices()[0].device_kind}, XLA_FLAGS={flags!r}")
    print(
        "| batch | env steps/s | ms per batched step | us per env step (all) | us per env step (raw physics) "
        "| overhead | compile (s) | qpos checksum |"
    )
    print("|---:|---:|---:|---:|---:|---:|---:|---:|")
    for r in rows:
        raw_us = r.get("raw_us_per_env_step")
        raw_cols = f"{raw_us:.3f} | {r['us_per_env_step'] / raw_us:.2f}x" if raw_us else "- | -"
        print(
            f"| {r['batch']} | {r['env_steps_per_s']:,.0f} | {r['ms_per_batched_step']:.3f} | "
            f"{r['us_per_env_step']:.3f} | {raw_cols} | {r['compile_s']:.1f} | {r['qpos_checksum']:.6f} |"
        )
    return 0


def main(argv: list[str] | None = None) -> int:
    return cli.run(__doc__, Options, prepare, execute, argv)


if __name__ == "__main__":
    sys.exit(main())
