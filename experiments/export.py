"""Export one seed's policy of a run as a small self-contained folder (the repo's ``policies/``): loadable by
``path=`` in every command that takes a run, with a model card.

    python -m experiments.export path=runs/l1_k2@1 out=policies/l1_sym0.5_seed1 \\
        card="trained on an H200, 2026-12-19, 412 s with compile" eval=results/l1_sym0.5_seed1.json

Writes ``out/config.json`` (the run's config, ``num_seeds=1`` and the seed's own ``seed``), ``out/checkpoints/<step>/``
with only the ``policy`` (weights and observation normaliser) and ``meta`` items (no training or env state: tens of
kB), and ``out/README.md``: what was trained (scenario, ratio, steps and control steps, the settings that differ from
today's defaults), how (the training command, ``card``) and, with ``eval=`` (``experiments.evaluate`` output
holding a summary line of this seed at this iteration: the last such line is used), its evaluation and the command
that measures it again. ``out`` must not exist; a refused ``eval=`` writes nothing.
"""

from __future__ import annotations

import dataclasses
import json
import shlex
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import ml_collections

from experiments import evaluate
from experiments.common import brax_runs, cli, options
from experiments.common import models as model_lib
from experiments.common import run_config as cfg_lib
from experiments.common.run_config import ConfigError
from ppo import checkpoint as ckpt_lib
from ppo.settings import setting, text


@dataclasses.dataclass(frozen=True)
class Options:
    path: str = setting(
        "", text("a run (dir, checkpoints dir or step dir); <run>@<i> for seed i of a num_seeds run"), "the policy"
    )
    seed_index: int = options.seed_index()
    out: str = options.out("", "the new folder (must not exist yet)")
    card: str = setting("", text(), "free text for the model card (the card, the date, the wall-clock)")
    eval: str = setting(
        "",
        text("a file (empty: none)"),
        "experiments.evaluate output with a summary line of this policy (its seed at its iteration)",
    )


def defaults():
    return options.defaults(Options)


# what a card reads from an experiments.evaluate summary line
EVAL_KEYS = (
    "scenario",
    "seed_index",
    "iteration",
    "policy",
    "seed",
    "max_seconds",
    "episodes",
    "mean_episode_duration_s",
    "ci95_episode_duration_s",
    "truncated_fraction",
    "nni",
)


def _evaluation_of(path: str, seed_index: int, iteration: Any, env_steps: Any = None) -> dict:
    """The last summary line of ``path`` (experiments.evaluate output) that is of this policy: seed ``seed_index`` at
    ``iteration`` after ``env_steps`` (where both the line and the policy say; its other lines may be other seeds of
    one stacked evaluation). ``ConfigError``, one line, for a line that is not JSON, one that lacks a key the card
    needs, or no line of this policy."""
    rows = []
    for number, line in enumerate(Path(path).read_text().splitlines(), 1):
        if not line.startswith("{"):
            continue
        try:
            row = json.loads(line)
        except json.JSONDecodeError as e:
            raise ConfigError(
                f"eval={path!r}: line {number} is not JSON ({e.msg}); allowed: the output of experiments.evaluate"
            ) from None
        missing = [k for k in EVAL_KEYS if not isinstance(row, dict) or k not in row]
        if missing:
            raise ConfigError(
                f"eval={path!r}: line {number} has no {', '.join(missing)}; allowed: an experiments.evaluate summary"
            )
        rows.append(row)
    if not rows:
        raise ConfigError(f"eval={path!r} holds no JSON line; allowed: the output of experiments.evaluate")
    steps = lambda r: f", {r['env_steps']} env steps" if r.get("env_steps") is not None else ""
    same_steps = lambda r: env_steps is None or r.get("env_steps") is None or r["env_steps"] == env_steps
    mine = [r for r in rows if r["seed_index"] == seed_index and r["iteration"] == iteration and same_steps(r)]
    if not mine:
        seen = ", ".join(sorted({f"seed {r['seed_index']} at iteration {r['iteration']}{steps(r)}" for r in rows}))
        wanted = f"seed {seed_index} at iteration {iteration}{steps({'env_steps': env_steps})}"
        raise ConfigError(
            f"eval={path!r} evaluates {seen}, not this policy ({wanted}); allowed: an evaluation of the exported policy"
        )
    return mine[-1]


def prepare(args: ml_collections.ConfigDict):
    if not args.out:
        raise ConfigError("out=<a new folder> is required")
    out = Path(args.out)
    if out.exists():
        raise ConfigError(f"out={args.out!r} already exists; allowed: a path that does not exist yet")
    model = model_lib.load(args.path, args.seed_index, baseline=False)
    if model.meta["network"].get("kind") == brax_runs.TRAINER:
        raise ConfigError(
            f"path={args.path!r} is a Brax run (experiments.brax_train); allowed: a run of experiments.train (a Brax "
            "run is already a small folder: evaluate, play or render it as it is)"
        )
    if args.eval and not Path(args.eval).is_file():
        raise ConfigError(f"eval={args.eval!r} is not a file; allowed: a file of experiments.evaluate output")
    evaluation = (
        _evaluation_of(args.eval, model.seed_index, model.meta.get("iteration"), model.meta.get("env_steps"))
        if args.eval
        else None
    )
    cli.out_dir(args.out, "out")  # the folder to be made: it, or the nearest folder above it, must be writable
    return model, evaluation


def _training_command(config: dict, differs: dict[str, Any]) -> str:
    """The ``experiments.train`` command that trains this one policy again: its scenario and seed (seed i of a
    K-seed run is the one-seed run of seed + i), the CPU-scaled keys (so that a CPU does not scale them down), and
    every setting that differs from the defaults."""
    keys = {"scenario": config["scenario"], "seed": config.get("seed", 0)}
    keys.update({k: config[k] for k in cfg_lib.CPU_SCALE if k in config})
    keys.update(differs)
    typed = [f"{k}={shlex.quote(cfg_lib.typed(v))}" for k, v in keys.items()]
    return "python -m experiments.train " + " ".join(typed)


def _wall_clock(model: model_lib.Model) -> str:
    """The run's training wall-clock to this policy's iteration, from its metrics.csv ("" where none is found)."""
    from ppo import logger as log_lib

    p = Path(model.path).absolute()
    run = next((q for q in (p, *p.parents) if (q / "config.json").is_file()), None)
    if run is None:
        return ""
    num_seeds = int(model.meta.get("config", {}).get("num_seeds", 1) or 1)
    log = (log_lib.seed_dir(run, model.seed_index) if num_seeds > 1 else run) / "metrics.csv"
    try:
        rows = [r for r in log_lib.read_rows(log) if r.get("iteration") == str(model.meta.get("iteration"))]
        return f"{float(rows[-1]['wall_time_s']):.0f} s" if rows else ""
    except (OSError, KeyError, ValueError):
        return ""


def model_card(out: str, model: model_lib.Model, config: dict, evaluation: dict | None, card: str) -> str:
    """The README of an exported policy: what it is, what it was trained on and how (the command), its evaluation
    and the command that repeats it, how to load and play it."""
    from envs import registry

    base = cfg_lib.default_config("gpu")  # the accelerator's defaults (the CPU's differ only in scale)
    base.scenario = config["scenario"]
    base = json.loads(cfg_lib.with_policy_rate(base).to_json())
    skip = {"run_dir", "resume", "stop_after_steps", "progress", "seed", "num_seeds", "scenario", "format_version"}
    differs = {k: v for k, v in config.items() if k not in skip and k != "env" and base.get(k) != v}
    differs.update({f"env.{k}": v for k, v in config.get("env", {}).items() if base.get("env", {}).get(k) != v})
    repeat = cfg_lib.saved_action_repeat(config)
    steps = int(model.meta.get("env_steps", 0))
    net = model.meta.get("network", {})
    scenario = config["scenario"]
    name = Path(out).name
    hidden = "x".join(str(h) for h in net.get("hidden_sizes", ()))
    value_hidden = "x".join(str(h) for h in net.get("value_hidden_sizes", ()))
    if scenario == "toy":
        what = "A policy of the toy env (`envs.toy`, a mirror-symmetric point mass, not the robot)"
    else:
        import kernel
        from envs import mirror

        what = (
            "A policy for the COMAN humanoid (IIT; `xml/coman.xml`, simulated in MuJoCo MJX) that drives the "
            'closed-loop gait kernel of Kasaei et al., "Learning Hybrid Locomotion Skills" (`kernel/`): its actions '
            f"are {mirror.NUM_RESIDUALS} joint residuals added to the kernel's joint targets and {mirror.NUM_PARAMS} "
            f"kernel parameters ({', '.join(f'`{f}`' for f in kernel.MODULATED_FIELDS)} of `kernel.Params`)"
        )
    ratio = config.get("sym_ratio")
    augmentation = (
        f"with symmetric data augmentation at `sym_ratio={ratio}`"
        if ratio
        else f"without symmetric data augmentation (`sym_ratio={ratio}`)"
    )
    lines = [
        f"# {name}",
        "",
        "## What it is",
        "",
        f"{what}. Network: {net.get('policy_obs_size') or net.get('obs_size')} observations -> "
        f"{net.get('action_size')} actions, an MLP of {hidden or '?'} {net.get('activation', '?')} units "
        f"(critic {value_hidden or hidden or '?'}), a Gaussian with a learned std; observations normalised by the "
        "statistics saved beside the weights.",
        "",
        f"Scenario `{scenario}`: {registry.describe(scenario, config.get('env', {}))}",
        "",
        "## Training",
        "",
        f"PPO (`ppo/`) {augmentation}, seed {config.get('seed')}: {steps:,} env steps at {200 // repeat} Hz = "
        f"{steps * repeat:,} control steps (iteration {model.meta.get('iteration')}).",
        "",
        "Settings that differ from today's defaults: "
        + (", ".join(f"`{k}={json.dumps(v)}`" for k, v in sorted(differs.items())) or "none"),
        "",
        "Train it again (on an accelerator; seed i of a K-seed run is the one-seed run of seed + i, so this trains"
        " this seed alone):",
        "",
        "    " + _training_command(config, differs),
        "",
    ]
    wall = _wall_clock(model)
    if card or wall:
        lines += [
            "Trained: "
            + "; ".join(x for x in (card.rstrip("."), f"{wall} of wall-clock to this iteration" if wall else "") if x)
            + ".",
            "",
        ]
    episodes, cap, seed = 256, 300.0, 1000  # the GPU protocol of docs/ablations.md, or the evaluation's own
    eval_scenario, kind, flags = scenario, "deterministic", ""
    if evaluation is not None:
        episodes, cap, seed = evaluation["episodes"], evaluation["max_seconds"], evaluation["seed"]
        eval_scenario, kind = evaluation["scenario"], evaluation["policy"]
        flags = " stochastic=true" if kind == "stochastic" else ""
    # scenario= as evaluate takes it: a robot scene (the toy is the run's own scenario, evaluate's default)
    where = f" scenario={eval_scenario}" if eval_scenario in registry.ROBOT_SCENARIOS else ""
    lines += [
        "## Evaluation",
        "",
    ]
    if evaluation is not None:
        ci = evaluation.get("ci95_episode_duration_s") or [float("nan")] * 2
        lines += [
            f"{evaluation['episodes']} {kind} episodes of `{eval_scenario}` (evaluation seed {seed}, apart from the "
            f"training seeds) capped at {cap:g} s ({evaluation.get('episode_length_cap')} env steps): mean duration "
            f"**{evaluation['mean_episode_duration_s']:.2f} s** (95 % CI {ci[0]:.2f}-{ci[1]:.2f}), "
            f"{evaluate.percent(evaluation['truncated_fraction'])} % at the cap, NNI {evaluation['nni']:.3f}, "
            f"MSI {evaluation.get('msi_deterministic', float('nan')):.3f} (mean actions) / "
            f"{evaluation.get('msi_stochastic', float('nan')):.3f} (sampled).",
            "",
            "    " + json.dumps(evaluation),
            "",
            "Measure it again:",
        ]
    else:
        lines += ["Not evaluated at export. Evaluate it (the GPU protocol of `docs/ablations.md`):"]
    lines += [
        "",
        f"    python -m experiments.evaluate path={out}{where} episodes={episodes} "
        f"eval_envs={episodes} max_seconds={cap:g} seed={seed}{flags}",
        "",
        "## Use it",
        "",
        "```python",
        "from ppo import policy",
        "",  # as ruff format writes it (it formats the README's code blocks)
        f'p = policy.load("{out}")  # weights, normaliser and network spec from this folder alone',
        "action = p.act(obs)  # obs [..., observations] -> action [..., actions]; the env is envs.registry.make_env",
        "```",
        "",
        f"Watch it: `python -m experiments.play path={out}` (a window; `headless=true` without a screen).",
        "",
    ]
    return "\n".join(lines)


def execute(args: ml_collections.ConfigDict, prepared) -> int:
    model, evaluation = prepared
    out = Path(args.out)
    config = dict(model.train_cfg)
    config.update(num_seeds=1, seed=int(config.get("seed", 0)) + model.seed_index)
    meta = {**model.meta, "config": config, "exported_from": str(args.path), "seed_index": model.seed_index}
    policy, normalizer = model.act_args
    step = int(model.meta.get("iteration", 0))
    ckpt_lib.save_policy(out / "checkpoints", step, policy, normalizer, meta)
    (out / "config.json").write_text(json.dumps(config, indent=2) + "\n")
    (out / "README.md").write_text(model_card(str(args.out), model, config, evaluation, args.card))
    print(f"exported {args.path} (seed {model.seed_index}, iteration {step}) to {out}")
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    return cli.run(__doc__, Options, prepare, execute, argv)


if __name__ == "__main__":
    sys.exit(main())
