"""Learning curves of several training runs in one figure (e.g. the sym_ratio sweep of the paper's Sec. V).

    python -m experiments.compare_runs runs=RUN_DIR,RUN_DIR,... [out=compare.png] [metrics=a,b,...] [smooth=10]
                                       [labels=name1,name2,...] [x=env_steps|control_steps|iteration]

Each run directory is one written by ``experiments.train`` (its ``metrics.csv`` and ``config.json``; a column
missing from a run is left out for it); the label of a run is its scenario, sym_ratio and seed (plus the PPO keys
that tell runs apart), or the given ``labels``. ``metrics`` are CSV columns, one panel each (default: training and
evaluation episode duration, NNI, policy entropy, approximate KL); training columns are smoothed by a moving average
over ``smooth`` rows (1: raw). Bad input (a directory without
``metrics.csv``, an unknown column, a bad value) prints one line and exits with code 2, writing nothing.
"""

from __future__ import annotations

import csv
import dataclasses
import json
import sys
from collections.abc import Sequence
from pathlib import Path

import ml_collections
import numpy as np

from experiments.common import cli, options
from experiments.common import config as cfg_lib
from experiments.common.config import ConfigError
from ppo import logger as log_lib
from ppo.settings import choice, floats, ints, setting, text

DEFAULT_METRICS = ("episode_duration_s", "eval_episode_duration_s", "nni", "entropy", "approx_kl")
LABEL_KEYS = ("mirror_weight_clip", "dual_clip", "num_envs", "learning_rate")  # shown when they differ between runs


def _smooth(x: np.ndarray, y: np.ndarray, window: int) -> tuple[np.ndarray, np.ndarray]:
    """Moving average over ``window`` rows (at most all of them), each value placed at its window's last x."""
    window = min(window, len(y))
    if window <= 1:
        return x, y
    return x[window - 1 :], np.convolve(y, np.ones(window) / window, mode="valid")


def _saved_config(path: Path) -> dict:
    """A run's saved config; {} without one."""
    if not path.is_file():
        return {}
    saved = cfg_lib.read_json(path)
    if not isinstance(saved, dict):
        raise ConfigError(f"{path} is not a run's config (a JSON object); allowed: the config.json a run wrote")
    return saved


def _action_repeat(run: Path, config: dict) -> int:
    """The run's ``env.action_repeat`` (1 when unset): from its config, or for ``seed_<k>`` of a multi-seed run
    (``num_seeds``) from the run directory above it."""
    if not config:
        parent = _saved_config(run.parent / "config.json")
        if any(run == log_lib.seed_dir(run.parent, i) for i in range(int(parent.get("num_seeds", 1)))):
            config = parent
    return cfg_lib.saved_action_repeat(config)


def _read_log(path: Path) -> list[dict[str, str]]:
    """A run's metrics.csv rows; ``ConfigError`` naming the file when it is not a readable CSV."""
    try:
        return log_lib.read_rows(path)
    except (OSError, UnicodeDecodeError, csv.Error) as e:
        raise ConfigError(f"{path} cannot be read as a training log ({str(e).splitlines()[0][:80]})") from None


def _labels(configs: list[dict]) -> list[str]:
    varying = [k for k in LABEL_KEYS if len({json.dumps(c.get(k)) for c in configs}) > 1]
    out = []
    for c in configs:
        text = f"{c.get('scenario', '?')} sym {c.get('sym_ratio', '?')} seed {c.get('seed', '?')}"
        out.append(text + "".join(f" {k}={c.get(k)}" for k in varying))
    return out


@dataclasses.dataclass(frozen=True)
class Options:
    runs: str = setting("", text("comma-separated run directories of experiments.train"), "the runs to compare")
    out: str = options.out("compare.png", "the figure (.png)")
    metrics: str = setting(",".join(DEFAULT_METRICS), text("comma-separated metrics.csv columns"), "one panel each")
    smooth: int = setting(10, ints(1), "moving average over this many rows (1: raw)")
    labels: str = setting(
        "",
        text("comma-separated, one per run"),
        "legend names (empty: scenario, sym_ratio, seed, the keys that differ)",
    )
    x: str = setting(
        "env_steps",
        choice(log_lib.X_AXES),
        "the x axis: env steps or control steps (million; env steps x env.action_repeat), or iterations",
    )
    x_max: float = setting(
        0.0, floats(0.0, special={0.0: "all rows"}), "rows up to this x only (in the x axis' units, e.g. 46.4)"
    )


def defaults():
    return options.defaults(Options)


def prepare(args: ml_collections.ConfigDict) -> tuple:
    if not args.runs:
        raise ConfigError("runs= is empty; allowed: comma-separated run directories, e.g. runs=runs/a,runs/b")
    runs = [Path(r) for r in cli.split_list("runs", args.runs)]
    for run in runs:
        if not (run / "metrics.csv").is_file():
            raise ConfigError(f"{str(run)!r} has no metrics.csv (not a run directory of experiments.train)")
    labels = cli.split_list("labels", args.labels) if args.labels else None
    if labels is not None and len(labels) != len(runs):
        raise ConfigError(f"labels= has {len(labels)} names for {len(runs)} run directories")
    out = Path(args.out)
    if out.suffix.lower() != ".png":
        raise ConfigError(f"out={str(out)!r} must end in .png")
    cli.out_file(args.out, "out")  # writable before any work
    metrics = cli.split_list("metrics", args.metrics)
    tables = [_read_log(run / "metrics.csv") for run in runs]
    configs = [_saved_config(run / "config.json") for run in runs]
    columns = set().union(*(set(rows[0]) if rows else set() for rows in tables))
    missing = [m for m in metrics if m not in columns]
    if missing:  # a column only some runs have (e.g. *_mirrored of augmented runs) is drawn for those
        raise ConfigError(
            f"{missing[0]!r} is not a column of any run's metrics.csv; allowed: " + ", ".join(sorted(columns))
        )
    return runs, out, metrics, args.smooth, labels, tables, configs


def execute(args: ml_collections.ConfigDict, prepared) -> int:
    runs, out, metrics, smooth, labels, tables, configs = prepared
    labels = labels or _labels(configs)
    repeats = [_action_repeat(run, c) for run, c in zip(runs, configs)]

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    cols = min(3, len(metrics))
    rows_n = -(-len(metrics) // cols)
    fig, axes = plt.subplots(rows_n, cols, figsize=(5 * cols, 3.6 * rows_n), squeeze=False)
    for ax, metric in zip(axes.flat, metrics):
        for i, (rows, label) in enumerate(zip(tables, labels)):
            if not rows or metric not in rows[0]:
                continue
            x, y = log_lib.metric_series(rows, metric, args.x, repeats[i])
            if args.x_max:
                x, y = x[x <= args.x_max], y[x <= args.x_max]
            color = f"C{i % 10}"  # one colour per run in every panel, also where some runs lack the column
            if metric.startswith("eval_"):
                ax.plot(x, y, "o-", label=label, markersize=3, color=color)
            else:
                ax.plot(*_smooth(x, y, smooth), label=label, color=color)
        ax.set_title(metric + ("" if metric.startswith("eval_") or smooth == 1 else f" (mean of {smooth})"))
        ax.set_xlabel(log_lib.X_AXES[args.x][2])
        if metric == "approx_kl":
            ax.set_yscale("log")
        ax.grid(alpha=0.3)
    for ax in list(axes.flat)[len(metrics) :]:
        ax.axis("off")
    axes.flat[0].legend(fontsize=8)
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=100)
    plt.close(fig)
    print(f"wrote {out} ({len(runs)} runs, {len(metrics)} panels)")
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    return cli.run(__doc__, Options, prepare, execute, argv)


if __name__ == "__main__":
    sys.exit(main())
