"""Fig. 5 of the paper from GPU runs: each run's training curve and every kept checkpoint of every seed evaluated
with its deterministic policy, all checkpoints of one scenario in one program.

    python -m experiments.paper.curves runs=runs/l1_sym0.5,runs/l1_sym0 out=results/curves
    python -m experiments.paper.curves runs=... out=... state=runs/curves.npz stop_after_seconds=540   # until exit 0

``runs`` are ``experiments.train`` run folders (several seeds each, ``num_seeds``; at most one per scenario and
ratio), each with its checkpoints kept at intervals (``checkpoint_every``, ``keep_checkpoints``: every 10M control
steps is the paper's granularity). Every checkpoint that holds a policy is played for every seed on ``episodes``
episodes capped at ``max_seconds`` in its training scenario (evaluation seed ``seed``, apart from the training
seeds): K checkpoints x S seeds stacked in one program per scenario (``experiments.evaluate``'s stacking), so the
time follows the longest episode, not the number of policies.

Writes ``out/evaluations.jsonl`` (every summary; a later call with the same out and protocol plays only what is
missing), ``out/curves.csv`` (one row per run, seed and checkpoint: control steps, mean duration with its 95 %
interval, the fraction at the cap, NNI, MSI), ``out/best.json`` (per configuration ``<scenario>_sym<ratio>``: the
seed whose last evaluated checkpoint lasts longest, as ``<step dir>@<seed>``, read by ``experiments.paper.table
sweep=<out>``; the paper kept "only the evolution until 50M time steps" for its tests) and ``out/curves.png`` (a row
per scenario: the training episodes' duration of the stochastic policy, the paper's Fig. 5, and the deterministic
evaluations, mean over seeds with their range). ``state=<file> stop_after_seconds=<s>`` pause and resume as in
``experiments.evaluate`` (exit code 75: run the same command again), and ``compact=true`` plays the tail at a
smaller batch. Bad input prints one line and exits with code 2.
"""

from __future__ import annotations

import dataclasses
import json
import sys
from collections.abc import Sequence
from pathlib import Path

import ml_collections
import numpy as np

from experiments import sweep as sweep_lib
from experiments.common import cli, options
from experiments.common import run_config as cfg_lib
from experiments.common.run_config import ConfigError
from ppo.settings import floats, setting, text


@dataclasses.dataclass(frozen=True)
class Options:  # each checkpoint in its run's own training scenario and env options (no env.<option>, no seed_index)
    runs: str = setting("", text("comma-separated experiments.train run folders"), "the runs whose checkpoints to play")
    episodes: int = options.episodes(128)
    max_seconds: float = options.max_seconds(120.0)
    best_within: float = setting(
        50e6,
        floats(0.0, special={0.0: "any checkpoint"}),
        "best.json chooses among checkpoints of at most this many control steps (200 Hz; the paper's tests: 50M)",
    )
    state: str = options.state()
    stop_after_seconds: float = options.stop_after_seconds()
    compact: bool = options.compact()
    compact_min_envs: int = options.compact_min_envs()
    eval_envs: int = options.eval_envs()
    chunk_seconds: float = options.chunk_seconds()
    seed: int = options.seed(1000)
    progress: bool = options.progress()
    compilation_cache: str = options.compilation_cache()
    out: str = options.out("results/curves")


def defaults() -> ml_collections.ConfigDict:
    return options.defaults(Options)


@dataclasses.dataclass
class Run:
    """One training run and the models of its checkpoints (every seed of each)."""

    path: Path
    config: str  # <scenario>_sym<ratio> (``experiments.sweep.config_name``)
    scenario: str
    ratio: float
    action_repeat: int  # control steps per env step
    models: list  # experiments.common.models.Model, checkpoint-major: (step 0: seeds 0..S-1), (step 1: ...), ...


def _load_run(raw: str) -> Run:
    from experiments.common import models as model_lib

    path = Path(raw)
    if not (path / "config.json").is_file() or not (path / "checkpoints").is_dir():
        raise ConfigError(
            f"runs: {raw!r} is not a training run (no config.json and checkpoints/); allowed: folders "
            "written by experiments.train"
        )
    saved = cfg_lib.read_saved(path / "config.json")
    steps = sorted(
        int(q.name) for q in (path / "checkpoints").glob("*") if q.name.isdigit() and (q / "policy").is_dir()
    )
    if not steps:
        raise ConfigError(f"runs: {raw!r} has no checkpoint with a policy; allowed: a run that saved checkpoints")
    seeds = int(saved.get("num_seeds", 1))
    models = [
        model_lib.load(f"{path / 'checkpoints' / str(step)}@{i}", baseline=False)
        for step in steps
        for i in range(seeds)
    ]
    scenario, ratio = str(saved["scenario"]), float(saved["sym_ratio"])
    return Run(
        path, sweep_lib.config_name(scenario, ratio), scenario, ratio, cfg_lib.saved_action_repeat(saved), models
    )


def prepare(args: ml_collections.ConfigDict) -> tuple[Path, list[Run]]:
    from experiments.common import models as model_lib

    out = cli.out_dir(args.out)
    if args.stop_after_seconds > 0 and not args.state:
        raise ConfigError(
            f"stop_after_seconds={args.stop_after_seconds:g} needs state=<file> to pause into; allowed: state=<file>, "
            "or stop_after_seconds=0"
        )
    runs = [_load_run(raw) for raw in cli.split_list("runs", args.runs)]
    seen: dict[str, Path] = {}
    for run in runs:
        if run.config in seen:
            raise ConfigError(
                f"runs: {run.path} and {seen[run.config]} are both {run.config}; allowed: one run per scenario and "
                "ratio (a configuration's seeds are one run's num_seeds)"
            )
        seen[run.config] = run.path
    for scenario in dict.fromkeys(r.scenario for r in runs):  # one program per scenario: checked before any compile
        models = [m for r in runs if r.scenario == scenario for m in r.models]
        models[0].env(scenario)  # the run's saved env options
        if len(models) > 1:
            model_lib.check_stackable(models, scenario, {}, args.chunk_seconds, False)
    return out, runs


def _protocol(args: ml_collections.ConfigDict) -> dict:
    """What decides the episodes and their numbers (the batch decides which reset keys a round draws)."""
    from experiments import evaluate as evaluate_lib

    return {
        "episodes": args.episodes,
        "max_seconds": args.max_seconds,
        "seed": args.seed,
    } | evaluate_lib.batch_protocol(args)


def _key(model, scenario: str, protocol: dict) -> str:
    return json.dumps([str(Path(model.path).absolute()), model.seed_index, scenario, protocol], sort_keys=True)


def execute(args: ml_collections.ConfigDict, prepared: tuple[Path, list[Run]]) -> int:
    from experiments import evaluate as evaluate_lib

    out, runs = prepared
    cli.start(args, out)
    store, protocol = out / "evaluations.jsonl", _protocol(args)
    done = cli.stored_evaluations(store) if store.is_file() else {}
    played_here = 0  # programs this call has played (before each later one: is there room to start it?)
    for scenario in dict.fromkeys(r.scenario for r in runs):
        todo = [m for r in runs if r.scenario == scenario for m in r.models if _key(m, scenario, protocol) not in done]
        if not todo:
            continue
        if played_here and (code := evaluate_lib.room_for_a_program(args, f"{scenario}'s program")) is not None:
            return code
        played_here += 1
        evargs = evaluate_lib.playing_args(args, scenario, ml_collections.ConfigDict())
        print(
            f"{scenario}: {len(todo)} policies in one program, {args.episodes} episodes of at most "
            f"{args.max_seconds:g} s each",
            file=sys.stderr,
        )
        summaries, code = evaluate_lib.until_paused(
            lambda: evaluate_lib.play(todo, scenario, {}, evargs), [m.given for m in todo]
        )
        if code is not None:
            return code
        recs = []
        for model, summary in zip(todo, summaries):
            rec = {
                "key": _key(model, scenario, protocol),
                "path": model.given,
                "scenario": scenario,
                "iteration": model.meta.get("iteration"),
                "env_steps": model.meta.get("env_steps"),
                **summary,
            }
            done[rec["key"]] = rec
            recs.append(rec)
        cli.append_evaluations(store, recs)
    rows = [_row(run, m, done[_key(m, run.scenario, protocol)]) for run in runs for m in run.models]
    cli.write_csv(out / "curves.csv", rows)
    best = best_models(runs, rows, args.best_within)
    (out / "best.json").write_text(json.dumps(best, indent=2) + "\n")
    plot(out / "curves.png", runs, rows, args)
    cli.emit({"best": best, **protocol}, out)
    return 0


def _row(run: Run, model, summary: dict) -> dict:
    env_steps = int(summary["env_steps"])
    return {
        "config": run.config,
        "run": str(run.path),
        "scenario": run.scenario,
        "ratio": run.ratio,
        "seed_index": model.seed_index,
        "iteration": summary["iteration"],
        "env_steps": env_steps,
        "control_steps": env_steps * run.action_repeat,
        "path": f"{Path(model.path).absolute()}@{model.seed_index}",  # absolute: best.json is read from elsewhere
        "mean_duration_s": summary["mean_episode_duration_s"],
        "ci95_lo_s": summary["ci95_episode_duration_s"][0],
        "ci95_hi_s": summary["ci95_episode_duration_s"][1],
        "truncated_fraction": summary["truncated_fraction"],
        "nni": summary.get("nni"),
        "msi_deterministic": summary.get("msi_deterministic"),
        "msi_stochastic": summary.get("msi_stochastic"),
    }


def best_models(runs: list[Run], rows: list[dict], within: float) -> dict:
    """Per configuration: the seed whose evaluation at the last checkpoint within ``within`` control steps (0: the
    last checkpoint) lasts longest, as ``experiments.paper.table sweep=`` reads it."""
    best = {}
    for run in runs:
        mine = [r for r in rows if r["config"] == run.config and (within <= 0 or r["control_steps"] <= within)]
        if not mine:
            print(f"note: {run.config} has no checkpoint within best_within={within:g} control steps", file=sys.stderr)
            continue
        last = max(r["control_steps"] for r in mine)
        row = max((r for r in mine if r["control_steps"] == last), key=lambda r: r["mean_duration_s"])
        best[run.config] = {
            "path": row["path"],
            "seed": row["seed_index"],
            "score": row["mean_duration_s"],
            "control_steps": last,
            "scenario": run.scenario,
            "ratio": run.ratio,
        }
    return best


def plot(path: Path, runs: list[Run], rows: list[dict], args: ml_collections.ConfigDict) -> None:
    """A row per scenario: the training curve (mean over seeds, range shaded) and the deterministic evaluations."""
    plt = cli.pyplot()
    scenarios = list(dict.fromkeys(r.scenario for r in runs))
    fig, axes = plt.subplots(len(scenarios), 2, figsize=(11, 3.4 * len(scenarios)), squeeze=False)
    for (left, right), scenario in zip(axes, scenarios):
        for run in (r for r in runs if r.scenario == scenario):
            label = f"sym {sweep_lib.RATIO_NAMES.get(run.ratio, f'{run.ratio:g}')}"
            seeds = max(m.seed_index for m in run.models) + 1
            train = sweep_lib.curve_rows(scenario, run.ratio, sweep_lib.seed_curves(run.path, seeds), run.action_repeat)
            if train:
                x = np.array([r["control_steps"] for r in train]) / 1e6
                (line,) = left.plot(x, [r["mean_duration_s"] for r in train], label=label)
                left.fill_between(
                    x,
                    [r["min_duration_s"] for r in train],
                    [r["max_duration_s"] for r in train],
                    color=line.get_color(),
                    alpha=0.2,
                )
                color = line.get_color()
            else:
                color = None
            mine = [r for r in rows if r["config"] == run.config]
            xs = sorted({r["control_steps"] for r in mine})
            ys = [[r["mean_duration_s"] for r in mine if r["control_steps"] == x] for x in xs]
            x = np.array(xs) / 1e6
            (line,) = right.plot(x, [np.mean(y) for y in ys], "o-", color=color, label=label)
            right.fill_between(x, [min(y) for y in ys], [max(y) for y in ys], color=line.get_color(), alpha=0.2)
        left.set_title(f"{scenario.upper()}: training episodes (stochastic policy)", fontsize=10)
        right.set_title(
            f"{scenario.upper()}: {args.episodes} deterministic episodes, cap {args.max_seconds:g} s", fontsize=10
        )
        for ax in (left, right):
            ax.set_ylabel("episode duration (s)")
            ax.legend(fontsize=8)
    for ax in axes[-1]:
        ax.set_xlabel("million control steps (200 Hz)")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main(argv: Sequence[str] | None = None) -> int:
    from experiments import evaluate as evaluate_lib

    evaluate_lib.start_clock()  # stop_after_seconds counts the checkpoints' loading and the compile too
    return cli.run(__doc__, Options, prepare, execute, argv)


if __name__ == "__main__":
    sys.exit(main())
