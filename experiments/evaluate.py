"""Evaluate a trained policy or the kernel alone: mean episode duration, NNI and MSI over N episodes (paper Table I).

    python -m experiments.evaluate path=runs/l1_sym0.5_seed0_... episodes=1000
    python -m experiments.evaluate path=runs/.../checkpoints/700 scenario=t1      # an L1 policy on the T1 test
    python -m experiments.evaluate path=runs/l1_k2 seed_index=1                   # seed 1 of a num_seeds=2 run
    python -m experiments.evaluate path=baseline scenario=l2                      # the gait kernel alone
    python -m experiments.evaluate path=... stochastic=true max_seconds=20        # the stochastic policy, 20 s cap
    python -m experiments.evaluate path=runs/a@0,runs/a@1,runs/b@0                # several policies in one program

``path`` is a run dir, its ``checkpoints/`` dir (latest step), one step dir, or ``baseline`` (zero actions: the kernel
alone); ``<path>@<i>`` is seed i of a ``num_seeds`` run. Several paths, comma-separated (runs of one network
architecture and env), are played at once in one program, each on the same episodes as it would be alone (the same
reset keys; with another batch size the physics may round differently), with a summary and JSON line each.
``scenario`` and ``env.<name>=<value>`` default to the training run's (l1 for the baseline). Episodes last until
the robot falls or ``max_seconds`` (default 1000 s, the paper's cap) and run ``eval_envs`` at a time in
parallel (one compiled function, chunks of ``chunk_seconds`` with a progress bar). The deterministic policy is
played unless ``stochastic=true``; MSI (paper eq. MSI) is reported both for the mean actions and for sampled ones
(``ppo.evaluation``). Prints a summary and one JSON line on stdout: mean, std and a 95 % interval (normal
approximation) of the episode duration, the fraction of episodes that reached the cap, NNI, MSI. Bad input prints one
line to stderr and exits with code 2.

A long evaluation spans several calls of limited time (the paper's 1000 episodes capped at 1000 s on a GPU lent
10 minutes at a time): ``state=<file> stop_after_seconds=<s>`` pauses at the end of a chunk when the next one (by
the last one's time) would end past ``s`` seconds after the start, writes every episode's state to the file and
exits with code 75; the same command again resumes from it, each episode where it was, and prints the summary of
one uninterrupted call. The file holds the physics' inputs alone (MJX's state, controls and forces; the rest is
recomputed at the next step), about 2 kB per robot episode compressed, so it can move to another machine and resume
there.

    python -m experiments.evaluate path=runs/a@0,runs/a@1 state=a.npz stop_after_seconds=540   # until exit 0

With ``compact=true`` the episodes still in play go on at a smaller batch once no policy has more of them than half
its rows (rounded up; halving again as they end, never below ``compact_min_envs`` envs in all: by default 256 on an
accelerator, 8 on a CPU; each size compiles once), so that the long tail of a 1000-s cap steps about as many envs as
are alive (a GPU's step time falls with the batch: docs/benchmarks.md). Each stretch at one batch size prints a
``pace:`` line on stderr. The episodes are the same; the physics of another batch size may round otherwise, and sampled
actions draw other noise. A compacted evaluation pauses and resumes like any other, exactly as if uninterrupted (a
state file of either kind resumes with either setting), and pauses before a new size's compile would run past
``stop_after_seconds``.
"""

from __future__ import annotations

import dataclasses
import json
import sys
import time
from collections.abc import Callable, Sequence
from typing import Any

import ml_collections
import numpy as np

from experiments.common import cli, options
from experiments.common import models as model_lib
from experiments.common import run_config as cfg_lib
from experiments.common.run_config import ConfigError
from ppo import evaluation
from ppo.settings import setting, text


@dataclasses.dataclass(frozen=True)
class Options(options.Playing):
    path: str = setting(
        "",
        text("a run, its checkpoints/ or a step folder, a policy folder, <run>@<i>, baseline; or several, a,b,c"),
        "what to play (several comma-separated: one program, the same episodes for each)",
    )
    episodes: int = options.episodes(1000)
    scenario: str = options.scenario_or_run()
    max_seconds: float = options.max_seconds(1000.0)
    stochastic: bool = options.stochastic()
    state: str = options.state()
    stop_after_seconds: float = options.stop_after_seconds()
    compact: bool = options.compact()
    compact_min_envs: int = options.compact_min_envs()


def defaults() -> ml_collections.ConfigDict:
    """The keys and defaults of this command (as every command's ``defaults``)."""
    return options.defaults(Options)


def evaluate_model(
    model: model_lib.Model, scenario: str, overrides: dict, args: ml_collections.ConfigDict, desc: str = "evaluate"
) -> dict:
    """Plays ``args.episodes`` episodes of ``model`` in ``scenario`` with env ``overrides`` (on top of the run's own
    where it is the training scenario); returns the summary dict (``summarize_episodes``)."""
    num_envs = batch_of(args)
    env, player = model_lib.player(model, scenario, overrides, num_envs, args.chunk_seconds, args.stochastic)
    max_steps = int(round(args.max_seconds / env.dt))
    result = evaluation.run_episodes(
        player, model.act_args, args.episodes, max_steps, args.seed, progress=args.progress, desc=desc, **_pausing(args)
    )
    return summarize_episodes(result, max_steps, env.dt)


def evaluate_models(models: list[model_lib.Model], scenario: str, overrides: dict, args) -> list[dict]:
    """``evaluate_model`` for K models of one architecture at once (``model_lib.stacked_player``); one summary each."""
    num_envs = batch_of(args)
    env, player, act_args = model_lib.stacked_player(
        models, scenario, overrides, num_envs, args.chunk_seconds, args.stochastic
    )
    max_steps = int(round(args.max_seconds / env.dt))
    result = evaluation.run_episodes(
        player, act_args, args.episodes, max_steps, args.seed, progress=args.progress, desc="evaluate", **_pausing(args)
    )
    return [summarize_episodes({k: v[i] for k, v in result.items()}, max_steps, env.dt) for i in range(len(models))]


def play(models: list[model_lib.Model], scenario: str, overrides: dict, args: ml_collections.ConfigDict) -> list[dict]:
    """One summary per model: one model alone (``evaluate_model``), several in one program (``evaluate_models``);
    ``scenario`` empty: the models' training scenario."""
    if len(models) == 1:
        return [evaluate_model(models[0], scenario, overrides, args)]
    return evaluate_models(models, scenario or models[0].scenario, overrides, args)


def batch_of(args: ml_collections.ConfigDict) -> int:
    """The episodes of one round (``eval_envs``, resolved): with the seed it decides which reset keys a round draws."""
    return args.eval_envs or min(args.episodes, model_lib.default_envs())


def batch_protocol(args: ml_collections.ConfigDict) -> dict[str, Any]:
    """What, beside the episodes, cap and seed, decides a stored evaluation's numbers (``experiments.paper.table``,
    ``.curves``): the resolved batch (which reset keys a round draws) and, where ``compact`` is on, its floor (the
    sizes a compacted round steps at)."""
    out: dict[str, Any] = {"eval_envs": batch_of(args), "compact": args.compact}
    if args.compact:
        out["compact_min_envs"] = evaluation.compact_floor(args.compact_min_envs)
    return out


# another command's keys that ``evaluate_model`` / ``evaluate_models`` read (episodes, pace, pause, compaction)
PLAYING_KEYS = ("episodes", "max_seconds", "seed", "chunk_seconds", "progress", "state", "stop_after_seconds")
PLAYING_KEYS += ("compact", "compact_min_envs")


def playing_args(args: ml_collections.ConfigDict, scenario: str, env: ml_collections.ConfigDict):
    """The arguments ``play`` takes for the deterministic policy in ``scenario``, from a command that declares
    ``PLAYING_KEYS`` and ``eval_envs`` (``experiments.paper.table``, ``.curves``)."""
    keys = {k: args[k] for k in PLAYING_KEYS}
    return ml_collections.ConfigDict(
        {**keys, "scenario": scenario, "env": env, "eval_envs": batch_of(args), "stochastic": False}
    )


def until_paused(call: Callable[[], Any], names: list[str] | None = None) -> tuple[Any, int | None]:
    """(``call()``, None), or (None, the exit code) where it paused (75, its line on stderr, and one of what the
    episodes begun say so far of each policy, ``names`` naming them) or was given another evaluation's state file (2,
    one line)."""
    try:
        return call(), None
    except evaluation.EvaluationPaused as paused:
        print(f"{paused}: run the same command again to go on", file=sys.stderr)
        print(paused.so_far_line(names), file=sys.stderr)
        return None, PAUSED_EXIT
    except evaluation.PausedStateError as bad:  # state= of another evaluation: refused before a step is played
        print(f"error: {bad}", file=sys.stderr)
        return None, 2


def room_for_a_program(args: ml_collections.ConfigDict, what: str) -> int | None:
    """None where ``stop_after_seconds`` leaves room to start another program (``PROGRAM_START_S``: its player's
    compile and first chunk; the commands load every checkpoint before the first) or is off; else ``PAUSED_EXIT``
    with its line on stderr. For a command that plays several programs in one call (``experiments.paper.table``,
    ``.curves``): checked before each after the first, so that a call near its limit stops before a compile it could
    not finish; what is stored stays."""
    limit = float(args.get("stop_after_seconds", 0.0))
    if limit <= 0 or not args.get("state") or time.monotonic() - _STARTED[0] + PROGRAM_START_S < limit:
        return None
    print(
        f"paused before {what} (less than {PROGRAM_START_S:g} s of stop_after_seconds left to start it): run the same "
        "command again to go on",
        file=sys.stderr,
    )
    return PAUSED_EXIT


def start_clock() -> None:
    """Starts the clock of ``stop_after_seconds`` (a command's start: its compiles count)."""
    _STARTED[0] = time.monotonic()


def _pausing(args: ml_collections.ConfigDict) -> dict[str, Any]:
    """``run_episodes``' compaction (``compact``) and pace lines, pause and resume: the state file, and a stop after
    ``stop_after_seconds`` of this process's wall time (counted from the command's start, so the compile counts);
    none for a command without these keys (``experiments.paper.walk`` and others that evaluate through
    ``evaluate_model``)."""
    compact: dict[str, Any] = {"compact": bool(args.get("compact", False)), "pace_log": "compact" in args}
    compact["compact_min_envs"] = int(args.get("compact_min_envs", 0))  # like compact, not part of the identity
    if not args.get("state"):
        return compact
    limit = float(args.get("stop_after_seconds", 0.0))
    # pause rather than start what would end past the limit (``run_episodes`` says how long it expects it to take)
    stop = (lambda ahead: time.monotonic() - _STARTED[0] + ahead >= limit) if limit > 0 else None
    # what the player was built for, beyond its sizes and the policies' digest (``ppo.evaluation._fingerprint``)
    identity = {
        "scenario": args.scenario,
        "env_overrides": json.loads(json.dumps(cfg_lib.env_overrides(args), default=str)),
        "stochastic": bool(args.stochastic),
    }
    return {**compact, "state_file": args.state, "should_stop": stop, "identity": identity}


_STARTED = [time.monotonic()]  # the command's start (``start_clock``; import time for a library call before)
PAUSED_EXIT = 75  # EX_TEMPFAIL: run the same command again
# a program's start on a GPU: its compile (60-120 s for stacked policies) and a first chunk
PROGRAM_START_S = 150.0


def summarize_episodes(result: dict, episode_length: int, dt: float | None) -> dict:
    """Per-episode arrays of ``ppo.evaluation.evaluate_episodes`` -> the summary numbers (means over episodes of the
    per-episode means; a 95 % interval of the mean duration, 1.96 standard errors)."""
    lengths = result["length"]
    n = int(lengths.shape[0])
    out = {
        "episodes": n,
        "episode_length_cap": episode_length,
        "mean_episode_length": float(np.mean(lengths)),
        "std_episode_length": float(np.std(lengths)),
        "truncated_fraction": float(np.mean(lengths >= episode_length)),
        "mean_return": float(np.mean(result["return"])),
    }
    if dt is not None:
        half = 1.96 * float(np.std(lengths, ddof=1)) / np.sqrt(n) if n > 1 else float("nan")
        out["mean_episode_duration_s"] = out["mean_episode_length"] * float(dt)
        out["std_episode_duration_s"] = out["std_episode_length"] * float(dt)
        out["ci95_episode_duration_s"] = [
            out["mean_episode_duration_s"] - half * float(dt),
            out["mean_episode_duration_s"] + half * float(dt),
        ]
    for key in ("nni", "msi_deterministic", "msi_stochastic"):
        if f"metric/{key}" in result:
            out[key] = float(np.mean(result[f"metric/{key}"]))
    return out


def main(argv: Sequence[str] | None = None) -> int:
    start_clock()  # stop_after_seconds counts the checkpoints' loading and the compile too
    return cli.run(__doc__, Options, prepare, execute, argv)


def prepare(args: ml_collections.ConfigDict) -> list[model_lib.Model]:
    """The models to play (one per comma-separated path), their scenario and env options checked."""
    if not args.path:
        raise ConfigError("path=<run> is required; allowed: a run, a policy folder, <run>@<i> or baseline")
    if args.stop_after_seconds > 0 and not args.state:
        raise ConfigError(
            f"stop_after_seconds={args.stop_after_seconds:g} needs state=<file> to pause into; allowed: state=<file>, "
            "or stop_after_seconds=0"
        )
    paths = [p.strip() for p in str(args.path).split(",")]
    if len(paths) > 1 and not all(paths):
        raise ConfigError(f"path={args.path!r} has an empty entry; allowed: comma-separated paths")
    models = [model_lib.load(p, args.seed_index) for p in paths]
    for model in models:
        model.env(args.scenario, cfg_lib.env_overrides(args))  # checks the scenario and env options
    if len(models) > 1:  # checks that they can share one program (before any compile)
        model_lib.check_stackable(
            models, args.scenario, cfg_lib.env_overrides(args), args.chunk_seconds, args.stochastic
        )
        scenario = args.scenario or models[0].scenario
        if any((args.scenario or m.scenario) != scenario for m in models):
            raise ConfigError(f"path={args.path!r} mixes training scenarios; allowed: pass scenario=, or one path")
    return models


def execute(args: ml_collections.ConfigDict, models: list[model_lib.Model]) -> int:
    results, code = until_paused(lambda: summaries(args, models), [p.strip() for p in str(args.path).split(",")])
    if code is not None:
        return code
    for summary in results:
        report(args, summary)
    return 0


def run(*args: str, **keys: Any) -> list[dict]:
    """Evaluates as ``python -m experiments.evaluate`` does, in this process: ``key=value`` strings and / or the
    keys as Python values (``path=result.run_dir, episodes=8``) -> one summary per path (its JSON line). Bad input
    raises ``ConfigError`` (its one line)."""
    start_clock()
    config = cli.parsed((Options,), cli.as_pairs(args, keys), defaults())
    cli.check((Options,), config)
    return summaries(config, prepare(config))


def summaries(args: ml_collections.ConfigDict, models: list[model_lib.Model]) -> list[dict]:
    """The prepared models played (one program for several), one summary each: what its JSON line holds."""
    cfg_lib.enable_compilation_cache(args.compilation_cache)
    results = play(models, args.scenario, cfg_lib.env_overrides(args), args)
    return [
        _summary(args, entry.strip(), model, result)
        for entry, model, result in zip(str(args.path).split(","), models, results)
    ]


def report(args: ml_collections.ConfigDict, summary: dict) -> None:
    """One model's summary line and JSON line."""
    msi = (
        f", MSI {summary['msi_deterministic']:.3f} (mean actions) / {summary['msi_stochastic']:.3f} (sampled)"
        if "msi_deterministic" in summary
        else ""
    )
    print(
        f"{summary['scenario']}: {summary['policy']} policy, {summary['episodes']} episodes: mean episode duration "
        f"{summary['mean_episode_duration_s']:.3f} s ({percent(summary['truncated_fraction'])}% reached the "
        f"{args.max_seconds:g} s cap), NNI {summary['nni']:.3f}{msi}"
    )
    print(json.dumps(summary))


def percent(fraction: float) -> str:
    """``fraction`` in percent for a report: whole numbers from 10 % up, one decimal below (0.5 % is not "0"), and 0
    only for none."""
    value = 100 * fraction
    return f"{value:.0f}" if value >= 10 or value == 0 else f"{value:.1f}"


def _summary(args: ml_collections.ConfigDict, path: str, model: model_lib.Model, result: dict) -> dict:
    """One model's summary (``path`` as given)."""
    scenario = args.scenario or model.scenario
    summary = {
        "path": path,
        "scenario": scenario,
        "seed_index": model.seed_index,
        "iteration": model.meta.get("iteration"),
        "env_steps": model.meta.get("env_steps"),
        "policy": "baseline" if model.is_baseline else ("stochastic" if args.stochastic else "deterministic"),
        "seed": args.seed,  # the evaluation seed (with episodes and max_seconds, what reproduces these episodes)
        "max_seconds": args.max_seconds,
        **result,
    }
    return summary


if __name__ == "__main__":
    sys.exit(main())
