"""Table I of the paper: episode duration on L1, L2 and T1, NNI and MSI of the baseline and four models.

    python -m experiments.paper.table l1_asym=<run> l1_sym=<run> l2_asym=<run> l2_sym=<run>
    python -m experiments.paper.table sweep=runs/sweep                # the best model of each configuration of a sweep
    python -m experiments.paper.table l1_sym=runs/cpu/l1_sym0.5@1 episodes=64 max_seconds=20 out=results/table_cpu

Rows: the kernel alone (``baseline``) and the models ``l1_asym``, ``l1_sym``, ``l2_asym``, ``l2_sym`` (a run dir or
checkpoint, ``<path>@<i>`` for seed i of a num_seeds run; a row left empty is reported as not run; ``sweep=<dir>``
fills the empty ones from ``<dir>/best.json`` written by ``experiments.sweep`` or ``experiments.paper.curves``).
Each row is evaluated with its deterministic policy on ``episodes`` episodes (the paper: 1000) capped at
``max_seconds`` (1000 s) in each of ``scenarios`` (``experiments.evaluate``'s protocol, the same for every row); NNI
and MSI are those on the row's training scenario (MSI: the sampled-action one, the paper's definition, and the
mean-action one beside it). In each scenario the model rows of one network and env play in one program (the
baseline alone), so the time follows the longest episode, not the number of rows; ``state=<file>
stop_after_seconds=<s>`` pause and resume as in ``experiments.evaluate`` (exit code 75: run the same command
again), and ``compact=true`` plays the tail at a smaller batch.

Writes ``out/table.md`` (ours beside the paper's numbers), ``out/table.csv`` and ``out/evaluations.jsonl`` (every
evaluation's summary; a later call with the same out, protocol and model reuses them instead of playing again) and
one JSON line.
"""

from __future__ import annotations

import dataclasses
import json
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from experiments.common import cli, options
from experiments.common.run_config import ConfigError
from ppo.settings import names, setting, text

ROWS = ("baseline", "l1_asym", "l1_sym", "l2_asym", "l2_sym")
ROW_NAMES = {
    "baseline": "Baseline",
    "l1_asym": "L1 Asym",
    "l1_sym": "L1 1/2 Sym",
    "l2_asym": "L2 Asym",
    "l2_sym": "L2 1/2 Sym",
}
SWEEP_CONFIGS = {"l1_asym": "l1_sym0", "l1_sym": "l1_sym0.5", "l2_asym": "l2_sym0", "l2_sym": "l2_sym0.5"}
# Kasaei et al., Table I: durations [s] on L1, L2, T1, NNI, MSI (None: "-")
PAPER = {
    "baseline": (3.47, 1.51, 1.87, None, None),
    "l1_asym": (104.5, 5.1, 4.8, 0.072, 1.42),
    "l1_sym": (202.2, 4.6, 4.8, 0.055, 1.19),
    "l2_asym": (321.9, 34.2, 27.8, 0.165, 1.23),
    "l2_sym": (193.7, 43.5, 21.0, 0.127, 0.99),
}
COLUMNS = ("l1", "l2", "t1")


_ROW = text("a run, a policy folder, <run>@<i> (empty: not run)")


@dataclasses.dataclass(frozen=True)
class Options(options.Playing):
    baseline: str = setting("baseline", text("baseline (empty: the row left out)"), "the kernel-alone row")
    l1_asym: str = setting("", _ROW, "the L1 Asym row's model")
    l1_sym: str = setting("", _ROW, "the L1 1/2 Sym row's model")
    l2_asym: str = setting("", _ROW, "the L2 Asym row's model")
    l2_sym: str = setting("", _ROW, "the L2 1/2 Sym row's model")
    sweep: str = setting("", text("a folder written by experiments.sweep (empty: none)"), "fills the empty rows")
    scenarios: str = setting(",".join(COLUMNS), names(COLUMNS), "the duration columns to evaluate")
    episodes: int = options.episodes(1000)
    max_seconds: float = options.max_seconds(1000.0)
    state: str = options.state()
    stop_after_seconds: float = options.stop_after_seconds()
    compact: bool = options.compact()
    compact_min_envs: int = options.compact_min_envs()
    out: str = options.out("results/table")


def defaults():
    return options.defaults(Options)


def prepare(args):
    from experiments.common import models as model_lib

    out = cli.out_dir(args.out)
    scenarios = cli.split_list("scenarios", args.scenarios)
    if args.stop_after_seconds > 0 and not args.state:
        raise ConfigError(
            f"stop_after_seconds={args.stop_after_seconds:g} needs state=<file> to pause into; allowed: state=<file>, "
            "or stop_after_seconds=0"
        )
    paths = {row: args[row] for row in ROWS if args[row]}
    if args.sweep:
        best = Path(args.sweep) / "best.json"
        if not best.is_file():
            raise ConfigError(f"sweep={args.sweep!r} has no best.json; allowed: a folder written by experiments.sweep")
        chosen = json.loads(best.read_text())
        for row, config in SWEEP_CONFIGS.items():
            if row not in paths and config in chosen:
                paths[row] = chosen[config]["path"]
    models = {row: model_lib.load(p, args.seed_index) for row, p in paths.items()}
    if not models:
        raise ConfigError(
            "no row to evaluate; allowed: baseline=baseline and/or l1_asym=, l1_sym=, l2_asym=, "
            "l2_sym=<run>, sweep=<dir>"
        )
    return out, models, scenarios


def _cell(value, digits: int = 2) -> str:
    return "-" if value is None else f"{value:.{digits}f}"


def markdown(results: dict, scenarios: list[str], args) -> str:
    head = (
        "| Learning configuration | "
        + " | ".join(f"{s.upper()} duration (s)" for s in COLUMNS)
        + " | NNI | MSI (sampled) | MSI (mean actions) |"
    )
    lines = [
        f"Each cell: ours (paper). Ours: {args.episodes} episodes per cell, deterministic policy, capped at "
        f"{args.max_seconds:g} s; 'not run' where no model or scenario was given.",
        "",
        head,
        "|" + "---|" * 7,
    ]
    for row in ROWS:
        paper = PAPER[row]
        got = results.get(row)
        cells = []
        for j, sc in enumerate(COLUMNS):
            ours = "not run" if got is None or sc not in got["durations"] else _cell(got["durations"][sc], 2)
            cells.append(f"{ours} ({_cell(paper[j], 2)})")
        nni = "not run" if got is None else _cell(got["nni"], 3)
        msi = "not run" if got is None else _cell(got["msi_stochastic"], 2)
        msi_det = "not run" if got is None else _cell(got["msi_deterministic"], 2)
        cells += [f"{nni} ({_cell(paper[3], 3)})", f"{msi} ({_cell(paper[4], 2)})", msi_det]
        label = ROW_NAMES[row] + ("" if got is None else f" `{got['model']}`")
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def execute(args, prepared) -> int:
    from experiments import evaluate as evaluate_lib
    from experiments.common import models as model_lib

    out, models, scenarios = prepared
    cli.start(args, out)
    store = out / "evaluations.jsonl"
    done = {}
    if store.exists():
        done = cli.stored_evaluations(store)
    overrides = cli.cfg_lib.env_overrides(args)
    protocol = {"episodes": args.episodes, "max_seconds": args.max_seconds, "seed": args.seed, "env": overrides}
    protocol |= evaluate_lib.batch_protocol(args)  # what decides the numbers
    key = lambda model, sc: json.dumps([model.path, model.label, sc, protocol], sort_keys=True, default=str)
    played_here = 0  # programs this call has played (before each later one: is there room to start it?)
    for sc in scenarios:
        # the rows still to play in this scenario, one program per network and env (the baseline alone)
        groups: dict[str, list[tuple[str, Any]]] = {}
        for row, model in models.items():
            if key(model, sc) not in done and all(key(m, sc) != key(model, sc) for g in groups.values() for _, m in g):
                program = (
                    "baseline"
                    if model.is_baseline
                    else model_lib.player_key(model, sc, overrides, 1, args.chunk_seconds, False, "")
                )
                groups.setdefault(program, []).append((row, model))
        evargs = evaluate_lib.playing_args(args, sc, args.env)
        for group in groups.values():
            names = ", ".join(ROW_NAMES[row] for row, _ in group)
            if played_here and (code := evaluate_lib.room_for_a_program(args, f"{sc}: {names}")) is not None:
                return code
            played_here += 1
            print(f"{sc}: {names}" + (f" ({len(group)} in one program)" if len(group) > 1 else ""), file=sys.stderr)
            played = [m for _, m in group]
            summaries, code = evaluate_lib.until_paused(
                lambda: evaluate_lib.play(played, sc, overrides, evargs), [ROW_NAMES[row] for row, _ in group]
            )
            if code is not None:
                return code
            for (row, model), summary in zip(group, summaries):
                done[key(model, sc)] = {"key": key(model, sc), "row": row, "scenario": sc, **summary}
            cli.append_evaluations(store, [done[key(m, sc)] for _, m in group])
    results, rows_csv = {}, []
    for row, model in models.items():
        got = {"model": model.label, "durations": {}, "nni": None, "msi_stochastic": None, "msi_deterministic": None}
        for sc in scenarios:
            s = done[key(model, sc)]
            got["durations"][sc] = s["mean_episode_duration_s"]
            rows_csv.append(
                {
                    "row": row,
                    "model": model.label,
                    "scenario": sc,
                    "mean_duration_s": s["mean_episode_duration_s"],
                    "ci95_lo_s": s["ci95_episode_duration_s"][0],
                    "ci95_hi_s": s["ci95_episode_duration_s"][1],
                    "truncated_fraction": s["truncated_fraction"],
                    "nni": s["nni"],
                    "msi_deterministic": s.get("msi_deterministic"),
                    "msi_stochastic": s.get("msi_stochastic"),
                    "episodes": s["episodes"],
                    "max_seconds": args.max_seconds,
                }
            )
            if sc == model.scenario and not model.is_baseline:
                got.update(
                    nni=s["nni"], msi_stochastic=s.get("msi_stochastic"), msi_deterministic=s.get("msi_deterministic")
                )
            print(f"{ROW_NAMES[row]} on {sc}: {s['mean_episode_duration_s']:.2f} s", file=sys.stderr)
        results[row] = got
    cli.write_csv(out / "table.csv", rows_csv)
    (out / "table.md").write_text(markdown(results, scenarios, args))
    cli.emit({"rows": results, "episodes": args.episodes, "max_seconds": args.max_seconds}, out)
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    from experiments import evaluate as evaluate_lib

    evaluate_lib.start_clock()  # stop_after_seconds counts the checkpoints' loading and the compile too
    return cli.run(__doc__, Options, prepare, execute, argv)


if __name__ == "__main__":
    sys.exit(main())
