"""The intermittent XLA:CPU hang at a result's first host read (docs/benchmarks.md, "Known problems"), measured: a
loop of K-seed toy ``Trainer.init`` calls, each read back once under a watchdog, run in child processes with and
without a candidate setting, alternating (ABAB), so that load and time of day fall on both arms alike.

    python -m experiments.bench.hang blocks=4 inits=50

Arm ``default``: JAX as installed. Arm ``no_eigen_mt``: ``XLA_FLAGS=--xla_cpu_multi_thread_eigen=false`` (the
setting that removed the same stacks in PyAutoLabs/PyAutoFit issues 1528 and 1530); ``sync_dispatch``:
``JAX_CPU_ENABLE_ASYNC_DISPATCH=false`` (synchronous CPU execution, the test suite's setting). A block is one child
process of ``inits`` inits; a hang (no result within ``timeout_s``) ends its block and is counted. Prints hangs per
arm and the inits run; a JSON line.
"""

from __future__ import annotations

import dataclasses
import os
import subprocess
import sys
import time
from collections.abc import Sequence

import ml_collections

from experiments.common import cli, options
from ppo.settings import ints, names, setting

ARMS = {
    "default": {},
    "no_eigen_mt": {"XLA_FLAGS": "--xla_cpu_multi_thread_eigen=false"},
    "sync_dispatch": {"JAX_CPU_ENABLE_ASYNC_DISPATCH": "false"},
}  # the test suite's setting (tests/conftest.py)

LOOP = """
import os, sys, threading
import jax, numpy as np
from envs import registry
from ppo.config import PPOConfig
from ppo.trainer import Trainer
start, count, timeout = int(sys.argv[1]), int(sys.argv[2]), float(sys.argv[3])
for i in range(start, start + count):
    cfg = PPOConfig(num_envs=8, unroll_length=8, num_minibatches=2, num_epochs=1, episode_length=10,
                    total_steps=256, num_seeds=2, sym_ratio=(0.0, 0.5)[i % 2])
    trainer = Trainer(registry.make_env("toy"), cfg)
    dog = threading.Timer(timeout, lambda: (print("HANG", i, flush=True), os._exit(3)))
    dog.start()
    state, _ = trainer.init(i)
    int(np.asarray(jax.device_get(state.iteration)).reshape(-1)[0])
    dog.cancel()
    print("OK", i, flush=True)
"""


@dataclasses.dataclass(frozen=True)
class Options:
    blocks: int = setting(4, ints(1), "blocks per arm, the arms alternating")
    inits: int = setting(50, ints(1), "inits per block")
    timeout_s: float = setting(40.0, options.POSITIVE, "an init not read back by then is a hang [s]")
    arms: str = setting("default,no_eigen_mt", names(tuple(ARMS)), "the arms (XLA settings) to compare")


def defaults():
    return options.defaults(Options)


def prepare(args: ml_collections.ConfigDict):
    return cli.split_list("arms", args.arms)


def execute(args: ml_collections.ConfigDict, arms: list[str]) -> int:
    stats = {arm: {"inits": 0, "hangs": 0, "seconds": 0.0} for arm in arms}
    for block in range(args.blocks):
        for arm in arms:
            env = {**os.environ, **ARMS[arm], "PYTHONUNBUFFERED": "1"}
            t0 = time.perf_counter()
            proc = subprocess.run(
                [sys.executable, "-c", LOOP, str(block * args.inits), str(args.inits), str(args.timeout_s)],
                env=env,
                capture_output=True,
                text=True,
            )
            lines = proc.stdout.splitlines()
            stats[arm]["inits"] += sum(ln.startswith(("OK", "HANG")) for ln in lines)
            stats[arm]["hangs"] += sum(ln.startswith("HANG") for ln in lines)
            stats[arm]["seconds"] += time.perf_counter() - t0
            print(
                f"block {block + 1}/{args.blocks} {arm}: {stats[arm]['hangs']} hangs in {stats[arm]['inits']} "
                f"inits (exit {proc.returncode})",
                file=sys.stderr,
            )
    print(f"{'arm':<14} {'inits':>6} {'hangs':>6} {'s per init':>11}")
    for arm, s in stats.items():
        print(f"{arm:<14} {s['inits']:>6} {s['hangs']:>6} {s['seconds'] / max(s['inits'], 1):>11.2f}")
    cli.emit({"blocks": args.blocks, "inits_per_block": args.inits, "arms": stats})
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    return cli.run(__doc__, Options, prepare, execute, argv)


if __name__ == "__main__":
    sys.exit(main())
