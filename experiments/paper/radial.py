"""Radial push test (paper Sec. V-C, Fig. 7): per direction, the largest push the robot survives in more than half of
the trials.

    python -m experiments.paper.radial paths=runs/l2_sym0,runs/l2_sym0.5,baseline out=results/radial
    python -m experiments.paper.radial paths=baseline scenarios=l1 directions=8 trials=4 force_step=100 max_force=1200

For every model, scenario (``l1``: flat, ``l2``: uneven ground), direction (``directions`` evenly spaced, 0 deg = the
robot's front, 90 deg = its left) and force level (``force_step``, 2 ``force_step``, ... up to ``max_force``) each of
``trials`` episodes walks in place, takes one push of that force for ``env.push.duration`` (25 ms) at the torso centre
``push_time`` seconds after the reset (no random pushes), and survives if it has not fallen ``survive_seconds`` after
the push. A direction's largest force is the last level before the first one survived by at most half of the trials
(the force raised in steps, as in the paper; 0 if the first level already fails). Every (direction, trial, level)
episode of a model and scenario is independent, so they all run in parallel, ``eval_envs`` at a time, through one
compiled function (``ppo.evaluation.run_episodes`` with per-env push schedules).

Writes ``out/radial.csv`` (model, scenario, direction, largest force), ``out/radial_trials.csv`` (the survived fraction
of every level), ``out/radial.png`` (one polar panel per model, a line per scenario) and one JSON line (also
``out/summary.json``): per model and scenario the strongest direction and its force, and the mean over directions.
The paper: 1300 N at 290 deg for its L2 model on flat ground.
"""

from __future__ import annotations

import dataclasses
import sys
from collections.abc import Sequence

import ml_collections
import numpy as np

from experiments.common import cli, options
from experiments.common.run_config import ConfigError
from ppo.settings import ints, names, setting

SCENE_NAMES = {"l1": "flat", "l2": "uneven"}


@dataclasses.dataclass(frozen=True)
class Options(options.Playing):
    paths: str = options.paths()
    scenarios: str = setting("l1,l2", names(tuple(SCENE_NAMES)), "the grounds: flat (l1), uneven (l2)")
    directions: int = setting(24, ints(1), "push directions, evenly spaced over 360 deg")
    trials: int = setting(8, ints(1), "episodes per direction and force")
    force_step: float = setting(25.0, options.POSITIVE, "force increment [N]")
    max_force: float = setting(2000.0, options.POSITIVE, "largest force tried [N] (>= force_step)")
    push_time: float = setting(1.0, options.POSITIVE, "push onset after the reset [s]")
    survive_seconds: float = setting(3.0, options.POSITIVE, "standing this long after the push counts as survived [s]")
    out: str = options.out("results/radial")


def defaults():
    return options.defaults(Options)


def prepare(args: ml_collections.ConfigDict):
    out = cli.out_dir(args.out)
    if args.max_force < args.force_step:
        raise ConfigError(
            f"max_force={args.max_force!r} is below force_step={args.force_step!r}; allowed: max_force >= force_step"
        )
    return out, cli.load_models(args), cli.split_list("scenarios", args.scenarios)


def levels_of(args) -> np.ndarray:
    return np.arange(1, int(np.floor(args.max_force / args.force_step + 1e-9)) + 1) * args.force_step


def largest_survived(fraction: np.ndarray, levels: np.ndarray) -> np.ndarray:
    """[directions, levels] survived fractions -> [directions] the last level before the first with fraction <= 0.5
    (0 where the first level fails)."""
    ok = fraction > 0.5
    first_fail = np.where(ok.all(axis=1), len(levels), np.argmin(ok, axis=1))
    return np.where(first_fail > 0, levels[np.maximum(first_fail - 1, 0)], 0.0)


def radial_test(model, scenario: str, args) -> tuple[np.ndarray, np.ndarray]:
    """(angles [deg] [D], survived fraction [D, L]) of one model in one scenario."""
    import jax

    from envs import pushes
    from experiments.common import models as model_lib
    from ppo import evaluation

    overrides = {**cli.cfg_lib.env_overrides(args), "push.interval": (1e4, 1e4)}  # only the scheduled push
    levels = levels_of(args)
    angles = np.arange(args.directions) * 360.0 / args.directions
    d_idx, l_idx, _ = np.meshgrid(
        np.arange(args.directions), np.arange(len(levels)), np.arange(args.trials), indexing="ij"
    )
    d_idx, l_idx = d_idx.ravel(), l_idx.ravel()
    rad = np.deg2rad(angles[d_idx])
    forces = (levels[l_idx])[:, None] * np.stack([np.cos(rad), np.sin(rad), np.zeros_like(rad)], axis=1)
    n = len(forces)
    num_envs = args.eval_envs or min(n, model_lib.default_envs())
    env, player = model_lib.player(model, scenario, overrides, num_envs, args.chunk_seconds)
    push_cfg = env.config.push
    if not push_cfg.enabled:
        raise ConfigError(f"scenario={scenario!r} has pushes disabled; allowed: a scenario with pushes (l1, l2)")

    def push_round(r: int) -> dict:
        idx = np.minimum(np.arange(r * num_envs, (r + 1) * num_envs), n - 1)
        return {"push": pushes.scheduled_pushes(args.push_time, forces[idx], push_cfg, env.control_dt)}

    max_steps = int(round((args.push_time + args.survive_seconds) / env.dt))
    result = evaluation.run_episodes(
        player,
        model.act_args,
        n,
        max_steps,
        args.seed,
        overrides=push_round,
        progress=args.progress,
        desc=f"radial {model.label} {scenario}",
    )
    survived = (np.asarray(jax.device_get(result["length"])) >= max_steps).astype(np.float64)
    return angles, survived.reshape(args.directions, len(levels), args.trials).mean(axis=2)


def plot(path, table: dict, models: list[str], scenarios: list[str], limit: float) -> None:
    plt = cli.pyplot()
    fig, axes = plt.subplots(
        1, len(models), subplot_kw={"projection": "polar"}, figsize=(4.2 * len(models), 4.4), squeeze=False
    )
    styles = {"l1": dict(color="tab:orange", ls="-"), "l2": dict(color="tab:blue", ls=":")}
    for ax, name in zip(axes[0], models):
        for sc in scenarios:
            angles, force = table[(name, sc)]
            th = np.deg2rad(np.append(angles, angles[0]))
            ax.plot(
                th,
                np.append(force, force[0]),
                lw=2,
                marker="o",
                ms=3,
                label=SCENE_NAMES.get(sc, sc),
                **styles.get(sc, {}),
            )
        ax.set_ylim(0, limit)
        ax.set_title(name, fontsize=10)
        ax.legend(loc="lower left", fontsize=8, bbox_to_anchor=(-0.1, -0.12))
    fig.suptitle("largest push survived in > 50 % of trials [N] (0 deg: front, 90 deg: left)", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def execute(args, prepared) -> int:
    out, models, scenarios = prepared
    cli.start(args, out)
    levels = levels_of(args)
    rows, trial_rows, table, summary = (
        [],
        [],
        {},
        {"levels_N": [float(levels[0]), float(levels[-1])], "trials": args.trials, "models": {}},
    )
    for model in models:
        for sc in scenarios:
            angles, frac = radial_test(model, sc, args)
            force = largest_survived(frac, levels)
            table[(model.label, sc)] = (angles, force)
            rows += [
                {"model": model.label, "scenario": sc, "direction_deg": a, "max_force_N": f}
                for a, f in zip(angles, force)
            ]
            trial_rows += [
                {
                    "model": model.label,
                    "scenario": sc,
                    "direction_deg": angles[d],
                    "force_N": levels[j],
                    "survived_fraction": frac[d, j],
                }
                for d in range(len(angles))
                for j in range(len(levels))
            ]
            best = int(np.argmax(force))
            summary["models"].setdefault(model.label, {})[sc] = {
                "best_direction_deg": float(angles[best]),
                "best_force_N": float(force[best]),
                "mean_force_N": float(np.mean(force)),
                "min_force_N": float(np.min(force)),
            }
            print(
                f"{model.label} on {SCENE_NAMES.get(sc, sc)} ground: largest push {force[best]:.0f} N at "
                f"{angles[best]:.0f} deg, mean over directions {np.mean(force):.0f} N",
                file=sys.stderr,
            )
    cli.write_csv(out / "radial.csv", rows)
    cli.write_csv(out / "radial_trials.csv", trial_rows)
    plot(out / "radial.png", table, [m.label for m in models], scenarios, float(levels[-1]))
    cli.emit(summary, out)
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    return cli.run(__doc__, Options, prepare, execute, argv)


if __name__ == "__main__":
    sys.exit(main())
