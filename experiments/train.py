"""Train the hybrid-locomotion policy with PPO and symmetric partial data augmentation.

    python -m experiments.train scenario=l1 sym_ratio=0.5 [key=value ...]
    python -m experiments.train resume=runs/l1_sym0.5_seed0_...   # continue exactly where it stopped
                                                                    # (= resume=true run_dir=...)
    python -m experiments.train preset=b_asym                     # a named learning arm (listed by --help)
    python -m experiments.train --help                                          # keys and defaults

A COMAN scenario's policy acts at the env's default rate, 50 Hz (``env.action_repeat=4``, ``envs.base``; the rate
``ppo.config.PPOConfig``'s defaults are for); ``env.action_repeat=1`` is the paper's 200 Hz. The run's
``config.json`` records it.

Bad input (unknown key, wrong type, out-of-range value, unknown scenario) prints one line and exits with code 2
before anything is written. The run directory gets ``config.json`` (the resolved config), ``metrics.csv``,
tensorboard events under ``tb/``, ``learning_curve.png`` and orbax checkpoints under ``checkpoints/``.

Multi-host: start the same command on every host with ``distributed=true``; ``jax.distributed.initialize`` reads the
coordinator, process count and id from the cluster environment (SLURM, Open MPI, TPU pods) or from
``coordinator_address=host:port num_processes=N process_id=i``. Envs are split over all devices of all hosts
(``num_envs`` must be divisible by the global device count). Process 0 claims (locks) and names the run dir, and
every process follows its outcome (a refusal in start-up is every process's one line); process 0 writes the logs,
all write checkpoints.
"""

from __future__ import annotations

import datetime
import errno
import json
import logging
import os
import shutil
import sys
import tempfile
from collections.abc import Sequence
from pathlib import Path
from typing import Any, cast

import jax
import ml_collections
import numpy as np
from jax.experimental import multihost_utils

import experiments
from envs import registry
from experiments.common import cli
from experiments.common import config as cfg_lib
from experiments.common.config import ConfigError
from experiments.common.run_lock import FolderLock
from ppo import trainer as ppo_trainer
from ppo.logger import CorruptLog
from ppo.presets import PRESETS, describe, preset_pairs
from ppo.runner import run_training


def _fail(message: str) -> int:
    print(f"error: {message}", file=sys.stderr)
    return 2


def _maybe_init_distributed(pairs: list[tuple[str, str]]) -> None:
    """``jax.distributed.initialize`` must run before any backend use, so it is parsed ahead of the rest."""
    pre = cfg_lib.apply_overrides(
        cfg_lib.default_config("cpu"),
        [(k, v) for k, v in pairs if k in ("distributed", "coordinator_address", "num_processes", "process_id")],
    )
    if pre.distributed:
        try:
            jax.distributed.initialize(
                coordinator_address=pre.coordinator_address or None,
                num_processes=pre.num_processes if pre.num_processes > 0 else None,
                process_id=pre.process_id if pre.process_id >= 0 else None,
            )
        except (RuntimeError, ValueError) as e:  # no cluster found, a bad address, a backend started too early
            raise ConfigError(
                f"distributed=true: jax.distributed.initialize failed: {str(e).splitlines()[0]}"
            ) from None


def parse(pairs: list[tuple[str, str]]) -> ml_collections.ConfigDict:
    """key=value pairs -> the resolved, range-checked config (a resumed run's saved one with the overrides that may
    change); raises ``ConfigError``. Writes nothing; ``jax.distributed.initialize`` runs first where asked."""
    # the key the user typed the run directory under, for the messages (resume=<run_dir> is a shorthand)
    dir_key = "resume" if any(k == "resume" and v.strip().lower() not in BOOL_WORDS for k, v in pairs) else "run_dir"
    pairs = _resume_shorthand(pairs)
    cfg_lib.apply_overrides(cfg_lib.default_config("cpu"), pairs)  # unknown keys and types, before the backend starts
    _maybe_init_distributed(pairs)
    config = cfg_lib.apply_overrides(cfg_lib.default_config(), pairs)
    if not config.resume and config.preset in PRESETS:  # the preset's settings first, the typed ones win
        config = cfg_lib.apply_overrides(cfg_lib.default_config(), preset_pairs(config.preset) + pairs)
    if config.resume:
        if not config.run_dir:
            raise ConfigError("resume=true needs run_dir=<an existing run directory>")
        saved_path = Path(config.run_dir) / "config.json"
        if not saved_path.is_file():
            raise ConfigError(f"{dir_key}={config.run_dir!r} has no config.json to resume from")
        saved = cfg_lib.from_saved(_saved_or_checkpoint_config(Path(config.run_dir), saved_path))
        saved = cfg_lib.with_policy_rate(saved, saved=True)  # a run from before the option: the rate it had
        if has_checkpoint(Path(config.run_dir)):  # a run restarted from step 0 (``claim``) keeps its own
            saved.stop_after_steps = 0  # one-shot: a resumed run goes on to total_steps unless told again
        config = cfg_lib.apply_overrides(saved, pairs)
        cfg_lib.check_resume(saved, config)
    else:
        config = cfg_lib.with_policy_rate(config)  # the policy rate, kept in config.json with the run
    cfg_lib.validate(config, tuple(registry.SCENARIOS))
    return config


def resolve(argv: Sequence[str]):
    """argv -> (resolved ConfigDict, env, run_dir); raises ``ConfigError`` for any bad input. Writes nothing."""
    config = parse(cfg_lib.split_args(argv))
    return (config, *check_run(config))


def check_run(config: ml_collections.ConfigDict):
    """The env of a parsed config and its run dir (named when not given; writable, not holding another run)."""
    try:
        env = registry.make_env(config.scenario, **cfg_lib.env_overrides(config))
    except (TypeError, ValueError, KeyError) as e:
        raise ConfigError(
            f"env overrides {cfg_lib.env_overrides(config)} rejected by make_env({config.scenario!r}): "
            f"{str(e).splitlines()[0] if str(e) else type(e).__name__}"
        ) from None
    if not config.run_dir:
        stamp = datetime.datetime.now().strftime("%Y%m%d-%H%M%S")
        config.run_dir = str(Path("runs") / f"{config.scenario}_sym{config.sym_ratio:g}_seed{config.seed}_{stamp}")
    run_dir = Path(config.run_dir)
    if not config.resume and has_checkpoint(run_dir):
        raise ConfigError(f"run_dir={str(run_dir)!r} already holds a run; pass resume=true or another run_dir")
    cli.out_dir(str(run_dir), "run_dir")
    return env, run_dir


def has_checkpoint(run_dir: Path) -> bool:
    """A finished checkpoint step (``checkpoints/<int>``; orbax's ``<int>.orbax-checkpoint-tmp-*`` folders of an
    interrupted save are not one)."""
    return any(p.name.isdigit() for p in (run_dir / "checkpoints").glob("*"))


# what a training run writes into its run dir (besides the lock); a run that died before its first checkpoint
# has these moved aside, nothing else
RUN_FILES = ("config.json", "metrics.csv", "learning_curve.png", "tb", "checkpoints")


def claim(config: ml_collections.ConfigDict, run_dir: Path, log=print) -> FolderLock:
    """Locks ``run_dir`` for this process, then settles what it holds (under the lock, so two commands cannot both
    find it free): a run with a checkpoint is resumed or refused as in ``resolve``; a run that never wrote one (it
    died in start-up) is started again from step 0 -- fresh, or on ``resume`` with its saved config --, its logs
    moved to ``abandoned_<time>/``; orbax temp folders of an interrupted save are removed."""
    lock = FolderLock(run_dir, log=log)
    try:
        for tmp in (run_dir / "checkpoints").glob("*.orbax-checkpoint-tmp*"):
            shutil.rmtree(tmp, ignore_errors=True)
        if has_checkpoint(run_dir):
            if not config.resume:
                raise ConfigError(f"run_dir={str(run_dir)!r} already holds a run; pass resume=true or another run_dir")
            return lock
        if (run_dir / "damaged_checkpoints").is_dir():
            raise ConfigError(
                f"run_dir={str(run_dir)!r} has no checkpoint that can be restored (see its "
                "damaged_checkpoints/); allowed: move damaged_checkpoints/ away to start it again"
            )
        if (run_dir / "config.json").is_file():  # a run that died before its first checkpoint: only its own files
            leftovers = [p for p in run_dir.iterdir() if p.name in RUN_FILES or p.name.startswith("seed_")]
            aside = Path(tempfile.mkdtemp(prefix=f"abandoned_{datetime.datetime.now():%Y%m%d-%H%M%S}_", dir=run_dir))
            for p in leftovers:
                shutil.move(str(p), str(aside / p.name))
            log(
                f"note: run_dir={str(run_dir)!r} held a run that never wrote a checkpoint; starting it again from "
                f"step 0 (its files moved to {aside.name}/)"
            )
        config.resume = False
        return lock
    except BaseException:
        lock.release(remove_empty_folder=True)
        raise


BOOL_WORDS = ("1", "true", "yes", "on", "0", "false", "no", "off")


def _saved_or_checkpoint_config(run_dir: Path, saved_path: Path) -> dict:
    """The run's config.json; if it cannot be read, the copy in its newest checkpoint's ``meta`` (with a note; the
    resumed run writes config.json again), else the one-line refusal naming the file."""
    try:
        return cfg_lib.read_json(saved_path)
    except ConfigError as e:
        copies = sorted(
            (int(p.parent.parent.name), p)
            for p in (run_dir / "checkpoints").glob("*/meta/metadata")
            if p.parent.parent.name.isdigit()
        )
        for step, path in reversed(copies):
            try:
                config = json.loads(path.read_text())["config"]
            except (OSError, UnicodeDecodeError, ValueError, KeyError, TypeError):
                continue
            print(
                f"note: {str(e).split('; allowed')[0]}; using the copy in {path.parent} (step {step})", file=sys.stderr
            )
            return config
        raise


def _resume_shorthand(pairs: list[tuple[str, str]]) -> list[tuple[str, str]]:
    """``resume=<run_dir>`` is ``resume=true run_dir=<run_dir>``."""
    out = []
    for key, value in pairs:
        if key == "resume" and value.strip().lower() not in BOOL_WORDS:
            out += [("resume", "true"), ("run_dir", value)]
        else:
            out.append((key, value))
    return out


def defaults() -> ml_collections.ConfigDict:
    """The keys and defaults of this command (``experiments.common.config.default_config`` for this backend)."""
    return cfg_lib.default_config()


def main(argv: Sequence[str] | None = None) -> int:
    presets = "\n".join(f"    {name}: {text}" for name, text in describe())
    return cli.run(
        f"{__doc__}\npresets (preset=<name>; ppo.presets, docs/ablations.md):\n{presets}\n",
        cfg_lib.SETTINGS,
        prepare,
        execute,
        argv,
        defaults=defaults,
        parse=parse,
        interrupted="interrupted: stopped (checkpoints written before are kept)",
    )


def prepare(config: ml_collections.ConfigDict):
    """The trainer (its state's memory checked), run dir and the run dir's lock (process 0) of a parsed config. With
    several processes (multi-host) they refuse, or go on, together: the checks' outcome is shared before process 0
    claims the folder (``claim`` may move a dead start's files aside), and the claim's outcome after it."""
    trainer, lock, failure = None, None, None
    try:
        env, _ = check_run(config)
        jax.config.update("jax_default_matmul_precision", config.matmul_precision)
        cfg_lib.enable_compilation_cache(config.compilation_cache)
        trainer = ppo_trainer.make_train(env, cfg_lib.ppo_config(config))
        check_memory(trainer)
    except BaseException as e:  # noqa: BLE001 -- shared first, so no process waits for one that has given up
        failure = e
    _agree_or_raise(config, failure)
    try:
        lock = claim(config, Path(config.run_dir), _log) if jax.process_index() == 0 else None
    except BaseException as e:  # noqa: BLE001
        failure = e
    try:
        _agree_or_raise(config, failure)
    except BaseException:
        if lock is not None:
            lock.release(remove_empty_folder=True)
        raise
    return trainer, Path(config.run_dir), lock


def _agree_or_raise(config: ml_collections.ConfigDict, failure: BaseException | None) -> None:
    """Raises this process's ``failure`` (bad input as ``ConfigError``, one line), or another process's refusal."""
    error = ""
    if isinstance(failure, ValueError):  # e.g. num_envs not divisible by the device count (ConfigError is one too)
        error = str(failure).splitlines()[0]
    elif isinstance(failure, OSError):
        error = (
            f"run_dir={config.run_dir!r} cannot be written ({failure.strerror}); allowed: a path in a folder you can "
            "write"
        )
    elif failure is not None:  # a bug or an interrupt: the others stop in one line, this process raises it as it is
        error = f"start-up failed ({type(failure).__name__})"
    error = agree_across_processes(config, error)
    if failure is not None and not isinstance(failure, (ValueError, OSError)):
        raise failure
    if error:
        raise ConfigError(error)


AGREE_BYTES = 4096  # room for one process's outcome (JSON) in the multi-host exchange


def agree_across_processes(config: ml_collections.ConfigDict, error: str) -> str:
    """Multi-host: only process 0 claims the run dir and names it, so every process takes process 0's ``run_dir`` and
    ``resume`` (``claim`` may restart a run that never wrote a checkpoint) and the first error of any process. One
    process: ``error`` as it is."""
    if jax.process_count() == 1:
        return error
    mine: dict[str, Any] = {"error": error}
    if jax.process_index() == 0:
        mine.update(resume=bool(config.resume), run_dir=config.run_dir)
    encoded = json.dumps(mine).encode()
    if len(encoded) > AGREE_BYTES:  # a very long path or message: the refusal still reaches everyone
        encoded = json.dumps({"error": "start-up failed (a run_dir or message too long to share)"}).encode()
    row = np.zeros(AGREE_BYTES, np.uint8)
    row[: len(encoded)] = np.frombuffer(encoded, np.uint8)
    rows = np.asarray(multihost_utils.process_allgather(row))  # (process_count, AGREE_BYTES), in process order
    outcomes = [json.loads(bytes(r).rstrip(b"\0")) for r in rows]
    if "run_dir" in outcomes[0]:
        config.resume, config.run_dir = outcomes[0]["resume"], outcomes[0]["run_dir"]
    errors = [f"process {i}: {o['error']}" if i else o["error"] for i, o in enumerate(outcomes) if o["error"]]
    return errors[0] if errors else ""


def execute(config: ml_collections.ConfigDict, prepared) -> int:
    trainer, run_dir, lock = prepared
    try:
        return _train(config, trainer, run_dir, _log)
    finally:
        if lock is not None:
            lock.release()


def _log(message: str) -> None:
    print(message, file=sys.stderr)


def _train(config: ml_collections.ConfigDict, trainer, run_dir: Path, log) -> int:
    ppo_config = trainer.config
    if jax.process_index() == 0:
        try:
            (run_dir / "config.json").write_text(json.dumps(cfg_lib.to_json_dict(config), indent=2) + "\n")
        except OSError as e:  # e.g. /proc, a read-only mount: the folder checks cannot see every such case
            return _fail(
                f"run_dir={str(run_dir)!r} cannot be written ({e.strerror}); allowed: a path in a folder you can write"
            )
    log(
        f"run_dir: {run_dir}  backend: {jax.default_backend()} x{jax.device_count()}  "
        f"{ppo_config.num_iterations} iterations of {ppo_config.steps_per_iteration} steps"
    )
    meta = {"config": cfg_lib.to_json_dict(config), "obs_size": trainer.obs_size, "action_size": trainer.action_size}
    try:
        result = run_training(trainer, cfg_lib.run_options(config), meta, log=log)
    except (CorruptLog, FileNotFoundError) as e:  # an unreadable log; no checkpoint that restores (one line each)
        return _fail(str(e).splitlines()[0])
    except Exception as e:  # a full disk surfaces through orbax and tensorstore as many types
        if not _is_disk_full(e):
            raise
        free = shutil.disk_usage(run_dir).free / 2**20
        _fail(
            f"no space left on device in run_dir={str(run_dir)!r} ({free:.1f} MiB free; a checkpoint of this run "
            f"needs about {checkpoint_mib(run_dir):.1f} MiB); the checkpoints written before are kept"
        )
        if _is_main_command():  # orbax's abandoned writes would print their tracebacks at the interpreter's exit
            sys.stdout.flush()
            sys.stderr.flush()
            os._exit(1)
        return 1  # a failure of the run, not of its input (2)
    summary = {k: v for k, v in result.items() if k != "state" and isinstance(v, (int, float))}
    log(json.dumps(summary))
    log(human_summary(run_dir, summary, config))
    if result.get("signal"):
        log(f"stopped by signal {result['signal']} at iteration {result['final_iteration']} (checkpoint written)")
        return 128 + int(result["signal"])
    return 0


def human_summary(run_dir: Path, summary: dict, config: ml_collections.ConfigDict) -> str:
    """A few lines after the JSON one: where the run is, its last episode (and evaluation) duration, what next."""
    lines = [f"run: {run_dir} (iteration {summary.get('final_iteration')}, {summary.get('env_steps', 0):,} env steps)"]
    if "episode_duration_s" in summary:
        lines.append(f"last training episodes: {summary['episode_duration_s']:.2f} s on average (stochastic policy)")
    if "eval_episode_duration_s" in summary:
        lines.append(f"last evaluation: {summary['eval_episode_duration_s']:.2f} s on average (deterministic policy)")
    seed = "@0" if int(config.get("num_seeds", 1)) > 1 else ""  # ml_collections: untyped get()  # pyright: ignore[reportArgumentType]
    lines.append(f"next: python -m experiments.evaluate path={run_dir}{seed} episodes=100")
    if config.scenario in registry.ROBOT_SCENARIOS:
        lines.append(f"      python -m experiments.render path={run_dir}{seed} seconds=10")
    lines.append(f"      python -m experiments.train resume={run_dir}   (to go on, with a larger total_steps=)")
    return "\n".join(lines)


def check_memory(trainer) -> None:
    """Refuses (ConfigError) a run whose state cannot fit: the env and training state (shapes from
    ``Trainer.abstract_state``, nothing allocated) held about three times (the state, the next state and the donated
    copy) plus one rollout's samples, against the memory the backend has (CPU: MemAvailable; GPU: the devices'
    limits). A lower bound: a run that passes may still need more (the solver's temporaries)."""
    leaves = jax.tree.leaves(trainer.abstract_state())
    state_bytes = sum(int(np.prod(x.shape)) * x.dtype.itemsize for x in leaves)
    cfg = trainer.config
    sample_floats = 2 * trainer.obs_size + trainer.action_size + 5  # obs, next obs, action, log-prob, reward, flags
    rollout_bytes = cfg.steps_per_iteration * cfg.num_seeds * sample_floats * 4
    need = 3 * state_bytes + rollout_bytes
    have = available_memory()
    if have is not None and need > have:
        raise ConfigError(
            f"num_envs={cfg.num_envs} (x num_seeds={cfg.num_seeds}) needs at least {need / 2**30:.1f} GiB "
            f"for its state and one rollout; this machine has {have / 2**30:.1f} GiB available; allowed: "
            f"num_envs up to about {int(cfg.num_envs * have / need)}"
        )


def available_memory() -> int | None:
    """Bytes the backend can use: the accelerators' limits summed, or MemAvailable on CPU (None: unknown)."""
    if jax.default_backend() != "cpu":
        stats = [d.memory_stats() or {} for d in jax.local_devices()]
        limits = [s.get("bytes_limit") for s in stats]
        return None if None in limits else int(sum(cast(list[int], limits)))  # (no None: checked)
    try:
        for line in Path("/proc/meminfo").read_text().splitlines():
            if line.startswith("MemAvailable:"):
                return int(line.split()[1]) * 1024
    except OSError:
        pass
    return None


def _is_main_command() -> bool:
    """This very command run as ``python -m experiments.train`` (not a sweep or a test calling it in-process)."""
    spec = getattr(sys.modules.get("__main__"), "__spec__", None)
    return experiments.AS_COMMAND and spec is not None and spec.name == "experiments.train"


class _DiskFullNoise(logging.Filter):
    """Drops the log records of orbax's background writes failing on a full disk (asyncio's "Task exception was never
    retrieved", absl's errors): the command reports a full disk in its own one line."""

    MARKS = ("No space left on device", "RESOURCE_EXHAUSTED", "Event loop is closed")

    def filter(self, record: logging.LogRecord) -> bool:
        text = record.getMessage()
        if record.exc_info and record.exc_info[1] is not None:
            text += f" {record.exc_info[1]!r}"
        return not any(mark in text for mark in self.MARKS)


for _name in ("asyncio", "absl"):
    logging.getLogger(_name).addFilter(_DiskFullNoise())
_default_unraisable = sys.unraisablehook


def _unraisable(info) -> None:
    """The same noise raised in tensorstore's callbacks into a closed event loop: dropped; the rest as usual."""
    if info.exc_value is not None and any(mark in repr(info.exc_value) for mark in _DiskFullNoise.MARKS):
        return
    _default_unraisable(info)


sys.unraisablehook = _unraisable


def _is_disk_full(e: BaseException | None) -> bool:
    """ENOSPC anywhere in the exception's chain (orbax wraps the OSError) or its message."""
    seen = set()
    while e is not None and id(e) not in seen:
        if isinstance(e, OSError) and e.errno == errno.ENOSPC or "No space left on device" in str(e):
            return True
        seen.add(id(e))
        e = e.__cause__ or e.__context__
    return False


def checkpoint_mib(run_dir: Path) -> float:
    """Size of the largest finished checkpoint step (the space the next one needs; 0 when none was written)."""
    sizes = [
        sum(f.stat().st_size for f in p.rglob("*") if f.is_file())
        for p in (run_dir / "checkpoints").glob("*")
        if p.name.isdigit()
    ]
    return max(sizes, default=0) / 2**20


if __name__ == "__main__":
    sys.exit(main())
