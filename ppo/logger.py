"""Host-side training logs: summaries of a chunk of iterations, a CSV, tensorboard events and a learning-curve PNG.

Only the main process (``jax.process_index() == 0``) writes. The CSV's header is chosen at the first row (or read
back on resume) and widened, the earlier rows kept with empty cells, when a row brings a metric it lacks. On resume,
rows past the restored iteration (written after the last checkpoint by a run that then died) are dropped so the file
describes one continuous run.
"""

from __future__ import annotations

import csv
import io
import math
import sys
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
from tensorboardX import SummaryWriter

BASE_COLUMNS: tuple[str, ...] = (
    "iteration",
    "env_steps",
    "wall_time_s",
    "steps_per_s",
    "episodes",
    "episode_return",
    "episode_length",
    "episode_duration_s",
    "nni",
    "loss",
    "policy_loss",
    "value_loss",
    "entropy",
    "approx_kl",
    "clip_frac",
    "grad_frac",
    "grad_weight",
    "grad_norm",
    "learning_rate",
    "learning_rate_mean",
    "explained_variance",
    "pushes_per_episode",
    "pushes_any_frac",
    "nan_skips",
    "nan_skips_total",
    "obs_nonfinite",
    "reward",
    "value",
    "minibatch_samples",
    "eval_episodes",
    "eval_episode_duration_s",
    "eval_episode_length",
    "eval_return",
    "eval_nni",
)
_MEAN_KEYS = (
    "loss",
    "policy_loss",
    "value_loss",
    "entropy",
    "approx_kl",
    "clip_frac",
    "grad_frac",
    "grad_weight",
    "grad_norm",
    "learning_rate_mean",
    "reward",
    "value",
    "explained_variance",
    "policy_param_norm",
    "obs_std_min",
)
# present only with a symmetry (ppo.diagnostics.symmetry_diagnostics) or augmentation (mirror loss)
_OPTIONAL_MEAN_KEYS = ("msi", "mirror_mse", "delta_sigma_sq", "policy_std", "mirror_loss")


class CorruptLog(ValueError):
    """A run's metrics.csv cannot be read back on resume; ``str()`` is the one line for the user."""


def summarize_chunk(metrics: Mapping[str, np.ndarray], wall_s: float, steps: int, dt: float | None) -> dict[str, float]:
    """One row from the per-iteration metrics ``[n]`` of a host call: episode means over the episodes that ended in
    the chunk, loss means over its iterations, sums of skip counts."""
    row: dict[str, float] = {
        "iteration": int(metrics["iteration"][-1]),
        "env_steps": int(metrics["env_steps"][-1]),
        "steps_per_s": steps / wall_s if wall_s > 0 else math.nan,
        "learning_rate": float(metrics["learning_rate"][-1]),
        "nan_skips": int(np.sum(metrics["nan_skips"])),
        "obs_nonfinite": int(np.sum(metrics["obs_nonfinite"])),
        "minibatch_samples": int(metrics["minibatch_samples"][-1]),
    }
    optional = tuple(
        k for k in metrics if k.endswith("_mirrored") or k in _OPTIONAL_MEAN_KEYS or k.startswith("policy_std/")
    )
    for key in _MEAN_KEYS + optional:
        row[key] = float(np.mean(metrics[key]))
    episodes = float(np.sum(metrics["episode/episodes"]))
    row["episodes"] = int(episodes)
    if episodes > 0:
        row["episode_return"] = float(np.sum(metrics["episode/return"]) / episodes)
        row["episode_length"] = float(np.sum(metrics["episode/length"]) / episodes)
        if dt is not None:
            row["episode_duration_s"] = row["episode_length"] * dt
        for key, value in metrics.items():
            if key.startswith("episode/metric/"):
                name = key[len("episode/metric/") :]
                row["nni" if name == "nni" else f"env/{name}"] = float(np.sum(value) / episodes)
            elif key.startswith("episode/count/"):  # e.g. pushes per finished episode
                row[f"{key[len('episode/count/') :]}_per_episode"] = float(np.sum(value) / episodes)
            elif key.startswith("episode/any/"):  # e.g. the fraction of finished episodes pushed at least once
                row[f"{key[len('episode/any/') :]}_any_frac"] = float(np.sum(value) / episodes)
        if "episode/truncated" in metrics:
            row["truncated_frac"] = float(np.sum(metrics["episode/truncated"]) / episodes)
        # falls within pushes.FALL_WINDOW_S of a push onset per push begun, overall and by force / direction bin
        # (over the finished episodes; empty where no such push was made)
        for key in metrics:
            if key.startswith("episode/count/pushes"):
                pushed = float(np.sum(metrics[key]))
                falls = metrics.get(key.replace("/pushes", "/push_falls", 1))
                if falls is not None and pushed > 0:
                    suffix = key[len("episode/count/pushes") :]
                    row[f"fall_rate_per_push{suffix}"] = float(np.sum(falls)) / pushed
    return row


def read_rows(csv_path: Path) -> list[dict[str, str]]:
    """The rows of a run's ``metrics.csv``."""
    with Path(csv_path).open(newline="") as f:
        return list(csv.DictReader(f))


def seed_dir(run_dir: Path, index: int) -> Path:
    """Where seed ``index`` of a several-seed run keeps its logs."""
    return Path(run_dir) / f"seed_{index}"


X_AXES = {
    "env_steps": ("env_steps", 1e6, "million env steps"),
    "control_steps": ("env_steps", 1e6, "million control steps"),
    "iteration": ("iteration", 1.0, "training iterations"),
}


def metric_series(
    rows: list[dict[str, str]], key: str, x: str = "env_steps", action_repeat: int = 1
) -> tuple[np.ndarray, np.ndarray]:
    """(x, values) of the rows where ``key`` is filled (eval columns only on eval rows); x is million env steps; with
    ``x="control_steps"``, million control steps (env steps x the run's ``action_repeat``: equal simulated time and
    physics for runs whose policies act at different rates); with ``x="iteration"``, the training iteration (one
    policy update each: what separates a run of 4096 envs from one of 32 at equal env steps)."""
    column, scale, _ = X_AXES[x]
    scale = scale / action_repeat if x == "control_steps" else scale
    pts = [(float(r[column]), float(r[key])) for r in rows if r.get(key) not in (None, "")]
    arr = np.array(pts, dtype=float).reshape(-1, 2)
    return arr[:, 0] / scale, arr[:, 1]


def summarize_eval(result: Mapping[str, np.ndarray], dt: float | None) -> dict[str, float]:
    """Eval columns from ``ppo.evaluation.evaluate_episodes`` output."""
    row = {
        "eval_episodes": int(result["length"].shape[0]),
        "eval_episode_length": float(np.mean(result["length"])),
        "eval_return": float(np.mean(result["return"])),
    }
    if dt is not None:
        row["eval_episode_duration_s"] = row["eval_episode_length"] * dt
    if "metric/nni" in result:
        row["eval_nni"] = float(np.mean(result["metric/nni"]))
    return row


class MetricsLogger:
    """CSV + tensorboardX + PNG under ``run_dir`` (no-op when ``enabled`` is False)."""

    def __init__(
        self,
        run_dir: Path,
        enabled: bool = True,
        resume_iteration: int | None = None,
        resume_env_steps: int | None = None,
    ):
        """``resume_iteration``: rows after it are dropped from the CSV; ``resume_env_steps``: tensorboard events after
        that step are purged (``SummaryWriter(purge_step=...)``), so both logs describe one continuous run."""
        self.run_dir = Path(run_dir)
        self.enabled = enabled
        self.csv_path = self.run_dir / "metrics.csv"
        self.png_path = self.run_dir / "learning_curve.png"
        self._columns: list[str] | None = None
        self._writer = None
        if not enabled:
            return
        if resume_iteration is not None and self.csv_path.exists():
            self._cut_back(resume_iteration)
        purge = None if resume_env_steps is None else int(resume_env_steps) + 1
        self._writer = SummaryWriter(logdir=str(self.run_dir / "tb"), purge_step=purge)

    def _cut_back(self, resume_iteration: int) -> None:
        """Keeps the rows up to ``resume_iteration``. An empty file starts again (with a note: its rows are lost); a
        last row cut short (a crash while it was written: no line end, or fewer cells than the header) is dropped
        with a note; a file that is not this logger's CSV (no ``iteration`` column, unreadable bytes, a row whose
        iteration is not an int) is refused, left as it is."""
        if self.csv_path.stat().st_size == 0:
            print(
                f"note: {self.csv_path} is empty; the rows before the resume are lost (tb/ still has them)",
                file=sys.stderr,
            )
            return
        try:
            with self.csv_path.open(newline="", encoding="utf-8") as f:
                text = f.read()
            reader = csv.DictReader(io.StringIO(text))
            columns = list(reader.fieldnames or [])
            rows = list(reader)
            if rows and (not text.endswith("\n") or any(v is None for v in rows[-1].values())):
                cut = rows.pop()
                print(
                    f"note: dropped the last row of {self.csv_path}, cut short while it was written (iteration "
                    f"{cut.get('iteration')!r}); the run goes on from its checkpoint",
                    file=sys.stderr,
                )
            if "iteration" not in columns:
                raise ValueError("no 'iteration' column")
            if any(None in r for r in rows):
                raise ValueError("a row has more fields than the header")
            kept = [r for r in rows if r.get("iteration") and int(r["iteration"]) <= resume_iteration]
        except (UnicodeDecodeError, csv.Error, ValueError) as e:
            raise CorruptLog(
                f"{self.csv_path} is not a training log ({str(e).splitlines()[0][:80]}); move it away "
                "to resume (a new one is written)"
            ) from None
        self._rewrite(kept, columns)

    def _rewrite(self, rows: list[dict[str, str]], columns: list[str]) -> None:
        """The CSV as ``rows`` under the header ``columns`` (cells a row lacks left empty), then this logger's."""
        tmp = self.csv_path.with_suffix(".csv.tmp")
        try:
            with tmp.open("w", newline="") as f:
                writer = csv.DictWriter(f, fieldnames=columns)
                writer.writeheader()
                writer.writerows(rows)
            tmp.replace(self.csv_path)  # atomic: the old rows are never lost half-way
        except BaseException:
            tmp.unlink(missing_ok=True)
            raise
        self._columns = columns

    def write(self, row: Mapping[str, Any]) -> None:
        if not self.enabled:
            return
        if self._columns is None:
            extra = sorted(k for k in row if k not in BASE_COLUMNS)
            self._columns = list(BASE_COLUMNS) + extra
            with self.csv_path.open("w", newline="") as f:
                csv.DictWriter(f, fieldnames=self._columns).writeheader()
        new = sorted(k for k in row if k not in self._columns)
        if new:  # a metric the header lacks (first seen later, or a run resumed by newer code): widen, keep every row
            self._rewrite(read_rows(self.csv_path), self._columns + new)
        with self.csv_path.open("a", newline="") as f:
            writer = csv.DictWriter(f, fieldnames=self._columns, extrasaction="ignore")
            writer.writerow({k: row.get(k, "") for k in self._columns})
        step = int(row["env_steps"])
        assert self._writer is not None  # set in __init__ whenever enabled
        for key, value in row.items():
            if key not in ("iteration", "env_steps") and isinstance(value, (int, float)) and math.isfinite(value):
                self._writer.add_scalar(key, value, global_step=step)
        self._writer.flush()

    def plot(self) -> None:
        """Learning curve from the whole CSV: episode duration (or length) and NNI/return against env steps."""
        if not self.enabled or not self.csv_path.exists():
            return
        import matplotlib  # on first use: the Agg backend must be chosen before pyplot is imported

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        rows = read_rows(self.csv_path)
        if not rows:
            return
        series = lambda key: metric_series(rows, key)

        has_seconds = any(r.get("episode_duration_s") for r in rows)
        dur_key, eval_key, unit = (
            ("episode_duration_s", "eval_episode_duration_s", "s")
            if has_seconds
            else ("episode_length", "eval_episode_length", "steps")
        )
        fig, axes = plt.subplots(1, 2, figsize=(11, 4))
        x, y = series(dur_key)
        axes[0].plot(x, y, label="training (stochastic policy)")
        x, y = series(eval_key)
        if len(x):
            axes[0].plot(x, y, "o-", label="eval (deterministic policy)")
        axes[0].set_xlabel("million env steps")
        axes[0].set_ylabel(f"mean episode duration [{unit}]")
        axes[0].legend()
        second = "nni" if any(r.get("nni") for r in rows) else "episode_return"
        x, y = series(second)
        axes[1].plot(x, y)
        axes[1].set_xlabel("million env steps")
        axes[1].set_ylabel("NNI" if second == "nni" else "mean episode return")
        for ax in axes:
            ax.grid(alpha=0.3)
        fig.tight_layout()
        fig.savefig(self.png_path, dpi=100)
        plt.close(fig)

    def close(self) -> None:
        if self._writer is not None:
            self._writer.close()
