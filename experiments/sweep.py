"""The symmetry-ratio sweep (paper Sec. V-A, Fig. 5): every ratio times K seeds on L1 and L2, learning curves, the
best model of each configuration.

    python -m experiments.sweep out=runs/sweep                                  # 5 ratios x 5 seeds x {L1, L2}
    python -m experiments.sweep scenarios=l1 ratios=0,0.5 seeds=2 train_args="num_envs=32 total_steps=1536000"

For each scenario and ratio (default 0, 1/8, 1/4, 1/2, 1) ``experiments.train`` trains ``seeds`` seeds vmapped in one
program (``num_seeds``) into ``out/<scenario>_sym<ratio>``, one configuration after the other in this process;
``train_args`` (space-separated ``key=value``) go to every training run. A configuration whose run dir already holds
a config.json is resumed (``resume=<dir>``), so an interrupted sweep continues where it stopped and a finished one is
only re-plotted.

The best model of a configuration is the seed with the largest mean training episode duration over the last tenth of
its logged iterations (the stochastic policy's curve of Fig. 5, read at its end; the paper keeps the best of its five
runs without saying how it chose). Writes ``out/best.json`` ({config: {"path": "<run dir>@<seed>", "seed", "score"}},
read by ``experiments.paper.table sweep=<out>``), ``out/curves.csv`` (scenario, ratio, env steps and control steps,
mean / min / max over seeds of the training episode duration) and ``out/learning_curves.png`` (one panel per
scenario, mean and spread per ratio against million control steps, the paper's 200 Hz steps whatever the policy's
rate).
"""

from __future__ import annotations

import dataclasses
import json
import math
import shlex
import sys
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from envs import registry
from experiments.common import cli, options
from experiments.common import run_config as cfg_lib
from experiments.common.run_config import RESUME_MUTABLE, ConfigError
from experiments.common.run_lock import FolderLock
from ppo.settings import float_list, ints, names, setting, text

RATIO_NAMES = {0.0: "0 (asym)", 0.125: "1/8", 0.25: "1/4", 0.5: "1/2", 1.0: "1/1"}


@dataclasses.dataclass(frozen=True)
class Options:
    out: str = options.out("runs/sweep", "the sweep's folder (one run per scenario and ratio, best.json)")
    scenarios: str = setting("l1,l2", names(registry.SCENARIOS), "the training scenarios")
    ratios: str = setting("0,0.125,0.25,0.5,1", float_list(0.0, 1.0), "the symmetric-augmentation ratios")
    seeds: int = setting(5, ints(1, 1024), "seeds per configuration (vmapped in one program)")
    train_args: str = setting(
        "", text("experiments.train key=value pairs, space-separated"), "added to every run (e.g. num_envs=32)"
    )
    progress: bool = options.progress()


def defaults():
    return options.defaults(Options)


def config_name(scenario: str, ratio: float) -> str:
    return f"{scenario}_sym{ratio:g}"


def prepare(args):
    out = cli.out_dir(args.out)
    scenarios = cli.split_list("scenarios", args.scenarios)  # toy included
    ratios = cli.float_list("ratios", args.ratios)
    extra = shlex.split(args.train_args)
    owned = {"scenario", "sym_ratio", "num_seeds", "run_dir", "resume", "progress"}
    for item in extra:
        key = item.partition("=")[0]
        if key in owned:
            raise ConfigError(f"train_args: {key!r} is set by the sweep; allowed: any other experiments.train key")
    # every training configuration is checked before the first one starts
    from experiments import train as train_cli

    for sc in scenarios:
        for r in ratios:
            train_cli.resolve(train_argv(out, sc, r, args, extra))
    return out, scenarios, ratios, extra


def train_argv(out: Path, scenario: str, ratio: float, args, extra: list[str]) -> list[str]:
    """The ``experiments.train`` arguments of one configuration: a fresh run, or ``resume=<dir>`` (with only the
    ``train_args`` a resume may change) where the run dir holds one."""
    run = out / config_name(scenario, ratio)
    progress = [f"progress={str(args.progress).lower()}"]
    if (run / "config.json").is_file():
        return [f"resume={run}", *[a for a in extra if a.partition("=")[0] in RESUME_MUTABLE], *progress]
    return [
        f"scenario={scenario}",
        f"sym_ratio={ratio:g}",
        f"num_seeds={args.seeds}",
        f"run_dir={run}",
        *extra,
        *progress,
    ]


def seed_curves(run: Path, seeds: int) -> list[tuple[np.ndarray, np.ndarray]]:
    """[(env steps, training episode duration)] per seed, rows without a finished episode left out."""
    curves = []
    for i in range(seeds):
        path = (run / "metrics.csv") if seeds == 1 else (run / f"seed_{i}" / "metrics.csv")
        rows = [r for r in cli.read_csv(path) if r.get("episode_duration_s", "") not in ("", "nan")]
        curves.append(
            (np.array([float(r["env_steps"]) for r in rows]), np.array([float(r["episode_duration_s"]) for r in rows]))
        )
    return curves


def curve_rows(scenario: str, ratio: float, curves: list[tuple[np.ndarray, np.ndarray]], repeat: int) -> list[dict]:
    """The rows of ``curves.csv`` of one configuration: at every env step that all its seeds logged, the mean, least
    and largest training episode duration over seeds (``repeat``: the run's env.action_repeat)."""
    steps = sorted(set.intersection(*(set(x.tolist()) for x, _ in curves))) if curves else []
    rows = []
    for s in steps:
        ys = [y[np.flatnonzero(x == s)[0]] for x, y in curves]
        rows.append(
            {
                "scenario": scenario,
                "ratio": ratio,
                "env_steps": s,
                "control_steps": s * repeat,
                "mean_duration_s": float(np.mean(ys)),
                "min_duration_s": float(np.min(ys)),
                "max_duration_s": float(np.max(ys)),
            }
        )
    return rows


def best_seed(curves: list[tuple[np.ndarray, np.ndarray]]) -> tuple[int, float]:
    """(seed, score): the largest mean duration over the last tenth (at least one row) of each seed's curve."""
    scores = [float(np.mean(y[-max(1, math.ceil(len(y) / 10)) :])) if len(y) else -np.inf for _, y in curves]
    i = int(np.argmax(scores))
    return i, scores[i]


def plot(path: Path, curves_rows: list[dict], scenarios: list[str]) -> None:
    plt = cli.pyplot()
    fig, axes = plt.subplots(len(scenarios), 1, figsize=(7, 3.2 * len(scenarios)), squeeze=False)
    for ax, sc in zip(axes[:, 0], scenarios):
        for ratio in dict.fromkeys(r["ratio"] for r in curves_rows if r["scenario"] == sc):
            mine = [r for r in curves_rows if r["scenario"] == sc and r["ratio"] == ratio]
            x = np.array([r["control_steps"] for r in mine]) / 1e6
            ax.plot(x, [r["mean_duration_s"] for r in mine], label=f"sym {RATIO_NAMES.get(ratio, f'{ratio:g}')}")
            ax.fill_between(x, [r["min_duration_s"] for r in mine], [r["max_duration_s"] for r in mine], alpha=0.2)
        ax.set_title(sc.upper(), fontsize=10)
        ax.set_ylabel("episode duration (s)")
        ax.legend(fontsize=8)
    axes[-1, 0].set_xlabel("million control steps (200 Hz; env steps x env.action_repeat)")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def execute(args, prepared) -> int:

    out, scenarios, ratios, extra = prepared
    try:  # one sweep per out folder at a time (each training run also locks its own run dir)
        lock = FolderLock(out, key="out", log=lambda m: print(m, file=sys.stderr))
    except ConfigError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    try:
        return _sweep(args, out, scenarios, ratios, extra)
    finally:
        lock.release()


def _sweep(args, out: Path, scenarios: list[str], ratios: list[float], extra: list[str]) -> int:
    from experiments import train as train_cli

    best, curves_rows, rates = {}, [], {}
    for sc in scenarios:
        for ratio in ratios:
            name = config_name(sc, ratio)
            print(f"== {name}: {' '.join(train_argv(out, sc, ratio, args, extra))}", file=sys.stderr)
            try:
                rc = train_cli.run(*train_argv(out, sc, ratio, args, extra)).code
            except ConfigError as e:  # what only the run finds (the configurations were checked in prepare)
                print(f"error: {e}", file=sys.stderr)
                rc = 2
            if rc != 0:
                print(f"error: training {name} failed (exit {rc})", file=sys.stderr)
                return rc
            saved = cfg_lib.read_saved(out / name / "config.json")
            seeds = int(saved.get("num_seeds", 1))
            repeat = rates[name] = cfg_lib.saved_action_repeat(saved)
            curves = seed_curves(out / name, seeds)
            i, score = best_seed(curves)
            best[name] = {"path": f"{out / name}@{i}", "seed": i, "score": score, "scenario": sc, "ratio": ratio}
            curves_rows += curve_rows(sc, ratio, curves, repeat)
    if len(set(rates.values())) > 1:  # e.g. a folder begun before the 50 Hz default, continued after it
        print(f"note: the configurations act at different rates (env.action_repeat {rates})", file=sys.stderr)
    (out / "best.json").write_text(json.dumps(best, indent=2) + "\n")
    cli.write_csv(out / "curves.csv", curves_rows)
    plot(out / "learning_curves.png", curves_rows, scenarios)
    cli.emit({"best": best}, out, "sweep_summary.json")
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    return cli.run(__doc__, Options, prepare, execute, argv)


if __name__ == "__main__":
    sys.exit(main())
