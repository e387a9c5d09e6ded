"""Other gaits (paper Sec. V-E, Fig. 9): the trained models walking forward while pushed, and walking in place on a
rotating platform, neither of which they were trained for.

    python -m experiments.paper.walk paths=runs/l2_sym0,runs/l2_sym0.5,baseline out=results/walk
    python -m experiments.paper.walk paths=baseline episodes=16 max_seconds=20 video=false

For each model and scenario (``walk``: a forward step-length command on flat ground with the L1 pushes; ``rotate``:
walking in place on a platform turning about the vertical axis) the deterministic policy plays ``episodes`` episodes
capped at ``max_seconds`` (``experiments.evaluate``'s protocol); with ``video=true`` one ``video_seconds`` episode of
each is rendered to ``out/<model>_<scenario>.mp4`` (``experiments.render``).

Writes ``out/walk.csv`` (model, scenario, mean / 95 % interval of the duration, fraction at the cap, NNI, MSI, the
distance walked in x per second of the video episode) and one JSON line (also ``out/summary.json``).
"""

from __future__ import annotations

import dataclasses
import sys
from collections.abc import Sequence

import ml_collections

from experiments import render
from experiments.common import cli, options
from ppo.settings import boolean, names, setting

SCENARIOS = ("walk", "rotate")


@dataclasses.dataclass(frozen=True)
class Options(options.Video, options.Playing):
    paths: str = options.paths()
    scenarios: str = setting(",".join(SCENARIOS), names(SCENARIOS), "the walking scenarios (paper Sec. V-E)")
    episodes: int = options.episodes(100)
    max_seconds: float = options.max_seconds(100.0)
    video: bool = setting(True, boolean(), "also a video of each model in each scenario")
    video_seconds: float = setting(10.0, options.POSITIVE, "the video's length [s]")
    tail_seconds: float = setting(0.5, options.NON_NEGATIVE, "video shown after a fall [s]")
    stochastic: bool = options.stochastic()
    out: str = options.out("results/walk")


def defaults():
    return options.defaults(Options)


def prepare(args):
    out = cli.out_dir(args.out)
    return out, cli.load_models(args), cli.split_list("scenarios", args.scenarios)


def execute(args, prepared) -> int:
    from experiments.evaluate import evaluate_model

    out, models, scenarios = prepared
    cli.start(args, out)
    rows = []
    for model in models:
        for sc in scenarios:
            s = evaluate_model(model, sc, cli.cfg_lib.env_overrides(args), args, desc=f"{model.label} {sc}")
            row = {
                "model": model.label,
                "scenario": sc,
                "episodes": s["episodes"],
                "mean_duration_s": s["mean_episode_duration_s"],
                "ci95_lo_s": s["ci95_episode_duration_s"][0],
                "ci95_hi_s": s["ci95_episode_duration_s"][1],
                "truncated_fraction": s["truncated_fraction"],
                "nni": s["nni"],
                "msi_stochastic": s.get("msi_stochastic"),
            }
            if args.video:
                vargs = ml_collections.ConfigDict({**args.to_dict(), "seconds": args.video_seconds})
                venv, qpos, lived, _ = render.play(model, sc, vargs)
                path = out / f"{model.label.replace('/', '_')}_{sc}.mp4"
                render.write_video(venv, qpos, path, vargs)
                row.update(
                    video=path.name,
                    video_seconds_lived=lived * venv.dt,
                    video_forward_speed_m_s=float(qpos[min(lived, len(qpos)) - 1, 0] - qpos[0, 0])
                    / max(lived * venv.dt, venv.dt),
                )
            rows.append(row)
            print(f"{model.label} {sc}: {row['mean_duration_s']:.2f} s", file=sys.stderr)
    cli.write_csv(out / "walk.csv", rows)
    cli.emit(
        {
            "max_seconds": args.max_seconds,
            "episodes": args.episodes,
            "models": {
                m.label: {r["scenario"]: r["mean_duration_s"] for r in rows if r["model"] == m.label} for m in models
            },
        },
        out,
    )
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    return cli.run(__doc__, Options, prepare, execute, argv)


if __name__ == "__main__":
    sys.exit(main())
