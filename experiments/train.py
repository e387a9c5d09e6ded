"""Train the hybrid-locomotion policy with PPO and symmetric partial data augmentation.

    python -m experiments.train scenario=l1 sym_ratio=0.5 [key=value ...]
    python -m experiments.train resume=runs/l1_sym0.5_seed0_...   # continue exactly where it stopped
    python -m experiments.train preset=b_asym                     # a named learning arm (listed by --help)
    python -m experiments.train --help                            # keys and defaults

    from experiments import train                                 # the same from Python: a Result
    result = train.run(scenario="toy", total_steps=8192)          # .run_dir, .policy, .metrics, .summary, .code

A COMAN scenario's policy acts at the env's default rate, 50 Hz (``env.action_repeat=4``; 1 is the paper's 200 Hz).
Bad input prints one line and exits with code 2 before anything is written. The run directory gets ``config.json``,
``metrics.csv``, ``tb/``, ``learning_curve.png`` and orbax checkpoints under ``checkpoints/``. Multi-host:
``distributed=true`` on every host (``experiments.common.multihost``; the ``ppo`` package's docstring).
"""

from __future__ import annotations

import json
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import jax
import ml_collections

from envs import registry
from experiments.common import cli, faults, multihost, startup
from experiments.common import run_config as cfg_lib
from experiments.common import run_dir as run_lib
from ppo import trainer as ppo_trainer
from ppo.presets import PRESETS, describe, preset_pairs
from ppo.train_loop import run_training


def parse(pairs: list[tuple[str, str]]) -> ml_collections.ConfigDict:
    """key=value pairs -> the resolved, range-checked config (a resumed run's saved one with the overrides that may
    change); raises ``ConfigError``. Writes nothing; ``jax.distributed.initialize`` runs first where asked."""
    dir_key, pairs = run_lib.typed_key(pairs), run_lib.resume_shorthand(pairs)
    cfg_lib.apply_overrides(cfg_lib.default_config("cpu"), pairs)  # unknown keys and types, before the backend starts
    multihost.maybe_init_distributed(pairs)
    config = cfg_lib.apply_overrides(cfg_lib.default_config(), pairs)
    if not config.resume and config.preset in PRESETS:  # the preset's settings first, the typed ones win
        config = cfg_lib.apply_overrides(cfg_lib.default_config(), preset_pairs(config.preset) + pairs)
    if config.resume:
        config = run_lib.resumed_config(config, pairs, dir_key)
    else:
        config = cfg_lib.with_policy_rate(config)  # the policy rate, kept in config.json with the run
    cfg_lib.validate(config, tuple(registry.SCENARIOS))
    return config


def resolve(argv: Sequence[str]):
    """argv -> (resolved ConfigDict, env, run_dir); raises ``ConfigError`` for any bad input. Writes nothing."""
    config = parse(cfg_lib.split_args(argv))
    return (config, *check_run(config))


def check_run(config: ml_collections.ConfigDict):
    """The env of a parsed config and its run dir (``experiments.common.run_dir.named``)."""
    return cfg_lib.make_env(config), run_lib.named(config)


def prepare(config: ml_collections.ConfigDict):
    """The trainer (its state's memory checked), run dir and the run dir's lock (process 0) of a parsed config;
    several processes refuse, or go on, together (``experiments.common.multihost.together``)."""

    def build():
        env, _ = check_run(config)
        jax.config.update("jax_default_matmul_precision", config.matmul_precision)
        cfg_lib.enable_compilation_cache(config.compilation_cache)
        trainer = ppo_trainer.make_train(env, cfg_lib.ppo_config(config))
        startup.check_memory(trainer)
        return trainer

    trainer, lock = multihost.together(config, build, lambda: run_lib.claim(config, Path(config.run_dir), _log))
    return trainer, Path(config.run_dir), lock


def train(config: ml_collections.ConfigDict, prepared, log=print) -> tuple[int, dict[str, Any]]:
    """Runs a prepared config to its end and releases its lock: (the command's exit code -- 0, 128 + n after signal
    n, 1 on a full disk, 2 for bad input only the run finds -- and the last logged row, {} without one)."""
    trainer, run_dir, lock = prepared
    saved = cfg_lib.to_json_dict(config)
    try:
        if jax.process_index() == 0:
            run_lib.write_config(run_dir, saved)
        log(f"run_dir: {run_dir}  backend: {jax.default_backend()} x{jax.device_count()}  "
            f"{trainer.config.num_iterations} iterations of {trainer.config.steps_per_iteration} steps")  # fmt: skip
        meta = {"config": saved, "obs_size": trainer.obs_size, "action_size": trainer.action_size}
        result = run_training(trainer, cfg_lib.run_options(config), meta, log=log)
    except Exception as e:  # a full disk surfaces through orbax and tensorstore as many types
        code = faults.exit_code(e, run_dir, log, "experiments.train")
        if code is None:
            raise
        return code, {}
    finally:
        if lock is not None:
            lock.release()
    summary = {k: v for k, v in result.items() if k != "state" and isinstance(v, (int, float))}
    log(json.dumps(summary))
    log(run_lib.summary_lines(run_dir, summary, config))
    if result.get("signal"):
        log(f"stopped by signal {result['signal']} at iteration {result['final_iteration']} (checkpoint written)")
        return 128 + int(result["signal"]), summary
    return 0, summary


def run(*args: str, seed_index: int = 0, **keys: Any) -> run_lib.Result:
    """Trains as ``python -m experiments.train`` does, in this process: ``args`` are ``key=value`` strings as typed,
    ``keys`` the same keys as Python values (``hidden_sizes=(64, 64)``; ``env={"push.force": (900, 900)}``). Bad
    input raises ``ConfigError`` (its one line) before anything is written. Returns the run's ``Result`` (seed
    ``seed_index``'s metrics and final policy)."""
    faults.install()
    config = parse(cli.as_pairs(args, keys))
    code, summary = train(config, prepare(config), log=_log)
    return run_lib.Result.of(Path(config.run_dir), code, summary, int(config.num_seeds), seed_index)


defaults = cfg_lib.default_config  # the keys and defaults of this command, for this backend


def main(argv: Sequence[str] | None = None) -> int:
    faults.install()
    presets = "\n".join(f"    {name}: {text}" for name, text in describe())
    return cli.run(
        f"{__doc__}\npresets (preset=<name>; ppo.presets, docs/ablations.md):\n{presets}\n",
        cfg_lib.SETTINGS,
        prepare,
        lambda config, prepared: train(config, prepared, log=_log)[0],
        argv,
        defaults=defaults,
        parse=parse,
        interrupted="interrupted: stopped (checkpoints written before are kept)",
    )


def _log(message: str) -> None:
    print(message, file=sys.stderr)


if __name__ == "__main__":
    sys.exit(main())
