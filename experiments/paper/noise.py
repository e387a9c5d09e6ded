"""Observation-noise robustness (paper Sec. V-D, Fig. 8): mean episode duration against the noise level.

    python -m experiments.paper.noise paths=runs/l2_sym0,runs/l2_sym0.5 out=results/noise
    python -m experiments.paper.noise paths=baseline levels=0,20,40 episodes=16 max_seconds=20

Every observation is multiplied by z ~ U(1, N), N = 1 + level / 100 (the env's ``obs_noise``), for the levels in
percent (default 0-40 % in steps of 5); the scenario (default ``l2``, uneven ground) pushes the robot with its usual
U(500, 850) N for 25 ms but at a fixed interval of ``push_interval`` seconds (3.5 s in the paper). ``episodes``
episodes per level and model, capped at ``max_seconds``; the noise level is a traced per-env value, so all levels run
in one compiled function, ``eval_envs`` episodes at a time. (The first observation of an episode, taken at the reset,
is noise-free; every later one is noisy.)

Writes ``out/noise.csv`` (model, level, mean / std / 95 % interval of the duration, fraction at the cap, NNI),
``out/noise.png`` (duration against noise, one line per model) and one JSON line (also ``out/summary.json``). The
paper: both of its L2 models stay above 30 s up to 20 % noise.
"""

from __future__ import annotations

import dataclasses
import sys
from collections.abc import Sequence

import numpy as np

from experiments.common import cli, options
from ppo.settings import choice, float_list, setting

MAX_LEVEL = 40.0  # [%] the paper's largest noise level (Fig. 8): N = 1.4


@dataclasses.dataclass(frozen=True)
class Options(options.Playing):
    paths: str = options.paths()
    scenario: str = setting("l2", choice(options.ROBOT), "the scenario of the noise test (the paper's: L2)")
    levels: str = setting(
        "0,5,10,15,20,25,30,35,40",
        float_list(0.0, MAX_LEVEL),
        "observation-noise levels [%] (the paper's range, Fig. 8)",
    )
    episodes: int = options.episodes(100)
    max_seconds: float = options.max_seconds(100.0)
    push_interval: float = setting(3.5, options.POSITIVE, "seconds between pushes [s]")
    out: str = options.out("results/noise")


def defaults():
    return options.defaults(Options)


def prepare(args):
    out = cli.out_dir(args.out)
    levels = cli.float_list("levels", args.levels)
    return out, cli.load_models(args), args.scenario, np.asarray(levels)


def noise_test(model, scenario: str, levels: np.ndarray, args) -> list[dict]:
    import jax.numpy as jnp

    from experiments.common import models as model_lib
    from experiments.evaluate import summarize_episodes
    from ppo import evaluation

    overrides = {**cli.cfg_lib.env_overrides(args), "push.interval": (args.push_interval, args.push_interval)}
    n = len(levels) * args.episodes
    level_of = np.repeat(levels, args.episodes)
    num_envs = args.eval_envs or min(n, model_lib.default_envs())
    env, player = model_lib.player(model, scenario, overrides, num_envs, args.chunk_seconds)
    max_steps = int(round(args.max_seconds / env.dt))

    def noise_round(r: int) -> dict:
        idx = np.minimum(np.arange(r * num_envs, (r + 1) * num_envs), n - 1)
        return {"obs_noise": jnp.asarray(1.0 + level_of[idx] / 100.0, jnp.float32)}

    result = evaluation.run_episodes(
        player,
        model.act_args,
        n,
        max_steps,
        args.seed,
        overrides=noise_round,
        progress=args.progress,
        desc=f"noise {model.label}",
    )
    rows = []
    for level in levels:
        sel = level_of == level
        s = summarize_episodes({k: v[sel] for k, v in result.items() if k != "records"}, max_steps, env.dt)
        rows.append(
            {
                "model": model.label,
                "scenario": scenario,
                "noise_pct": float(level),
                "episodes": s["episodes"],
                "mean_duration_s": s["mean_episode_duration_s"],
                "std_duration_s": s["std_episode_duration_s"],
                "ci95_lo_s": s["ci95_episode_duration_s"][0],
                "ci95_hi_s": s["ci95_episode_duration_s"][1],
                "truncated_fraction": s["truncated_fraction"],
                "nni": s["nni"],
            }
        )
    return rows


def plot(path, rows: list[dict], max_seconds: float) -> None:
    plt = cli.pyplot()
    fig, ax = plt.subplots(figsize=(5.5, 3.8))
    for name in dict.fromkeys(r["model"] for r in rows):
        mine = [r for r in rows if r["model"] == name]
        x = [r["noise_pct"] for r in mine]
        ax.plot(x, [r["mean_duration_s"] for r in mine], marker="o", label=name)
        ax.fill_between(x, [r["ci95_lo_s"] for r in mine], [r["ci95_hi_s"] for r in mine], alpha=0.2)
    ax.axhline(max_seconds, color="grey", lw=0.8, ls="--", label=f"cap {max_seconds:g} s")
    ax.set_xlabel("observation noise (%)")
    ax.set_ylabel("mean episode duration (s)")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def execute(args, prepared) -> int:
    out, models, scenario, levels = prepared
    cli.start(args, out)
    rows = []
    for model in models:
        rows += noise_test(model, scenario, levels, args)
        for r in rows[-len(levels) :]:
            print(f"{model.label}: noise {r['noise_pct']:g} %: {r['mean_duration_s']:.2f} s", file=sys.stderr)
    cli.write_csv(out / "noise.csv", rows)
    plot(out / "noise.png", rows, args.max_seconds)
    cli.emit(
        {
            "scenario": scenario,
            "push_interval_s": args.push_interval,
            "max_seconds": args.max_seconds,
            "episodes_per_level": args.episodes,
            "models": {
                m.label: {f"{r['noise_pct']:g}": r["mean_duration_s"] for r in rows if r["model"] == m.label}
                for m in models
            },
        },
        out,
    )
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    return cli.run(__doc__, Options, prepare, execute, argv)


if __name__ == "__main__":
    sys.exit(main())
