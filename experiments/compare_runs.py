"""Learning curves of several training runs in one figure (e.g. the sym_ratio sweep of the paper's Sec. V).

    python -m experiments.compare_runs RUN_DIR [RUN_DIR ...] [out=compare.png] [metrics=a,b,...] [smooth=10]
                                       [labels=name1,name2,...]

Each run directory is one written by ``experiments.train`` (its ``metrics.csv`` and ``config.json``; a column missing from a run is left out for it); the label of a
run is its scenario, sym_ratio and seed (plus the PPO keys that tell runs apart), or the given ``labels``. ``metrics`` are CSV
columns, one panel each (default: training and evaluation episode duration, NNI, policy entropy, approximate KL);
training columns are smoothed by a moving average over ``smooth`` rows (1: raw). Bad input (a directory without
``metrics.csv``, an unknown column, a bad value) prints one line and exits with code 2, writing nothing.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Sequence

import numpy as np

from experiments import config as cfg_lib
from ppo import logger as log_lib

DEFAULT_METRICS = ("episode_duration_s", "eval_episode_duration_s", "nni", "entropy", "approx_kl")
LABEL_KEYS = ("mirror_weight_clip", "dual_clip", "num_envs", "learning_rate")  # shown when they differ between runs


def _fail(message: str) -> int:
    print(f"error: {message}", file=sys.stderr)
    return 2


def _smooth(x: np.ndarray, y: np.ndarray, window: int) -> tuple[np.ndarray, np.ndarray]:
    """Moving average over ``window`` rows (at most all of them), each value placed at its window's last x."""
    window = min(window, len(y))
    if window <= 1:
        return x, y
    return x[window - 1:], np.convolve(y, np.ones(window) / window, mode="valid")


def _saved_config(path: Path) -> dict:
    """A run's saved config with today's key names (``experiments.config.RENAMED``); {} without one."""
    if not path.is_file():
        return {}
    return {cfg_lib.RENAMED.get(k, k): v for k, v in json.loads(path.read_text()).items()}


def _labels(configs: list[dict]) -> list[str]:
    varying = [k for k in LABEL_KEYS if len({json.dumps(c.get(k)) for c in configs}) > 1]
    out = []
    for c in configs:
        text = f"{c.get('scenario', '?')} sym {c.get('sym_ratio', '?')} seed {c.get('seed', '?')}"
        out.append(text + "".join(f" {k}={c.get(k)}" for k in varying))
    return out


def parse(argv: Sequence[str]) -> tuple[list[Path], Path, list[str], int, list[str] | None]:
    """argv -> (run dirs, output PNG, metrics, smoothing window, labels); raises ValueError with the one-line message."""
    runs, out, metrics, smooth, labels = [], Path("compare.png"), list(DEFAULT_METRICS), 10, None
    for arg in argv:
        key, sep, value = arg.partition("=")
        if not sep:
            runs.append(Path(arg))
        elif key == "out":
            out = Path(value)
        elif key == "metrics":
            metrics = [m for m in value.split(",") if m]
        elif key == "labels":
            labels = value.split(",")
        elif key == "smooth":
            if not value.isdigit() or int(value) < 1:
                raise ValueError(f"smooth={value!r} is not an int >= 1")
            smooth = int(value)
        else:
            raise ValueError(f"unknown key {key!r}; allowed: out, metrics, smooth, labels (and run directories)")
    if not runs:
        raise ValueError("no run directory given; usage: compare_runs RUN_DIR [RUN_DIR ...] [out=...] [metrics=...]")
    for run in runs:
        if not (run / "metrics.csv").is_file():
            raise ValueError(f"{str(run)!r} has no metrics.csv (not a run directory of experiments.train)")
    if labels is not None and len(labels) != len(runs):
        raise ValueError(f"labels= has {len(labels)} names for {len(runs)} run directories")
    if out.suffix.lower() != ".png":
        raise ValueError(f"out={str(out)!r} must end in .png")
    if not metrics:
        raise ValueError("metrics= is empty; give CSV columns, e.g. metrics=episode_duration_s,entropy")
    return runs, out, metrics, smooth, labels


def main(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv and argv[0] in ("-h", "--help"):
        print(__doc__)
        return 0
    try:
        runs, out, metrics, smooth, labels = parse(argv)
    except ValueError as e:
        return _fail(str(e))
    tables = [log_lib.read_rows(run / "metrics.csv") for run in runs]
    columns = set().union(*(set(rows[0]) if rows else set() for rows in tables))
    missing = [m for m in metrics if m not in columns]
    if missing:  # a column only some runs have (e.g. *_mirrored of augmented runs) is drawn for those
        return _fail(f"{missing[0]!r} is not a column of any run's metrics.csv; allowed: " + ", ".join(sorted(columns)))
    configs = [_saved_config(run / "config.json") for run in runs]
    labels = labels or _labels(configs)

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
            x, y = log_lib.metric_series(rows, metric)
            color = f"C{i % 10}"  # one colour per run in every panel, also where some runs lack the column
            if metric.startswith("eval_"):
                ax.plot(x, y, "o-", label=label, markersize=3, color=color)
            else:
                ax.plot(*_smooth(x, y, smooth), label=label, color=color)
        ax.set_title(metric + ("" if metric.startswith("eval_") or smooth == 1 else f" (mean of {smooth})"))
        ax.set_xlabel("million env steps")
        if metric == "approx_kl":
            ax.set_yscale("log")
        ax.grid(alpha=0.3)
    for ax in list(axes.flat)[len(metrics):]:
        ax.axis("off")
    axes.flat[0].legend(fontsize=8)
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=100)
    plt.close(fig)
    print(f"wrote {out} ({len(runs)} runs, {len(metrics)} panels)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
