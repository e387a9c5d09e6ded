"""One pushed episode in detail (paper Sec. V-B, Fig. 6): gravity in the torso frame, NNI, foot forces, NNI per group.

    python -m experiments.paper.behaviour path=runs/l2_sym0 out=results/behaviour
    python -m experiments.paper.behaviour path=baseline scenario=l1 force=600 direction_deg=90

The model walks in place for ``seconds`` (5 s) in ``scenario`` (default ``l2``) and takes a single push of ``force``
(850 N) for ``env.push.duration`` (25 ms) at ``push_time`` (2.54 s) towards ``direction_deg`` (0 = the robot's front,
90 = its left; the paper does not give the direction), no random pushes; the deterministic policy unless
``stochastic=true``. Every control step (200 Hz) records the unit gravity vector in the torso frame, the global NNI
(eq. 5: mean |a_i| over the 23 residuals), the normal force of each foot over the robot's weight m g, and the NNI
of each joint group (legs, arms, waist).

Writes ``out/behaviour.csv`` (one row per step), ``out/behaviour.png`` (four panels against time, the push shaded;
the groups' NNI as stacked bars of ``bar_steps``-step means, as in the paper's figure) and one JSON line (also
``out/summary.json``): whether the robot stood, the peak NNI during and after the push, the mean NNI before it;
with ``video=true`` (default) also ``out/behaviour.mp4`` (``experiments.render``).
"""

from __future__ import annotations

import dataclasses
import sys
from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np

from experiments import render
from experiments.common import cli, options
from experiments.common.run_config import ConfigError
from ppo.settings import boolean, choice, floats, ints, setting

if TYPE_CHECKING:
    from envs.base import ComanEnv

GROUPS = ("legs", "arms", "waist")


@dataclasses.dataclass(frozen=True)
class Options(options.Video, options.Playing):
    path: str = options.path()
    scenario: str = setting("l2", choice(options.ROBOT), "the scenario of the episode (the paper's Fig. 6: L2)")
    seconds: float = setting(5.0, options.POSITIVE, "episode length [s]")
    push_time: float = setting(2.54, options.POSITIVE, "push onset [s] (before seconds)")
    force: float = setting(850.0, options.NON_NEGATIVE, "push force [N]")
    direction_deg: float = setting(0.0, floats(), "push direction in the robot's heading frame [deg] (0: forward)")
    stochastic: bool = options.stochastic()
    bar_steps: int = setting(10, ints(1), "control steps per bar of the figure's influence plot")
    video: bool = setting(True, boolean(), "also out/behaviour.mp4 of the episode (experiments.render)")
    out: str = options.out("results/behaviour")


def defaults():
    return options.defaults(Options)


def prepare(args):
    out = cli.out_dir(args.out)
    if args.push_time >= args.seconds:
        raise ConfigError(
            f"push_time={args.push_time:g} is not before seconds={args.seconds:g}; allowed: 0 < push_time < seconds"
        )
    from experiments.common import models as model_lib

    return out, model_lib.load(args.path, args.seed_index), args.scenario


def make_record(env):
    """record(state, action) -> the figure's per-step values (of the state the action is taken in)."""
    import jax.numpy as jnp

    from envs.base import GROUPS as JOINT_GROUPS

    torso = env.ids.torso_body
    weight = float(env.mj_model.body_subtreemass[env.ids.root_body]) * 9.81

    def record(state, action):
        rot = state.pipeline_state.xmat[:, torso]  # [B, 3, 3] torso to world
        gravity = jnp.einsum("bji,j->bi", rot, jnp.array([0.0, 0.0, -1.0]))  # world -z in the torso frame
        nni_joint = jnp.abs(jnp.clip(action[:, :23], -1.0, 1.0))
        out = {
            "gravity": gravity,
            "nni": nni_joint.mean(axis=1),
            "qpos": state.pipeline_state.qpos,
            "foot_force": state.info["sensors"].foot_force / weight,
        }
        out.update({f"nni_{g}": nni_joint[:, jnp.asarray(idx)].mean(axis=1) for g, idx in JOINT_GROUPS.items()})
        return out

    return record


def record_episode(model, scenario: str, args) -> tuple[dict, dict, ComanEnv]:
    """(records {name: [T, ...]}, per-episode results, env) of the one pushed episode."""
    import jax

    from envs import pushes
    from experiments.common import models as model_lib
    from ppo import evaluation

    overrides = {**cli.cfg_lib.env_overrides(args), "push.interval": (1e4, 1e4)}
    probe = model.env(scenario, overrides)
    env, player = model_lib.player(
        model,
        scenario,
        overrides,
        1,
        args.chunk_seconds,
        args.stochastic,
        record=make_record(probe),
        record_name="behaviour",
    )
    angle = np.deg2rad(args.direction_deg)
    force = args.force * np.array([[np.cos(angle), np.sin(angle), 0.0]])
    push = pushes.scheduled_pushes(args.push_time, force, env.config.push, env.control_dt)
    max_steps = int(round(args.seconds / env.dt))
    result = evaluation.run_episodes(
        player,
        model.act_args,
        1,
        max_steps,
        args.seed,
        overrides=lambda r: {"push": push},
        progress=args.progress,
        desc=f"behaviour {model.label}",
    )
    steps = int(result["length"][0])
    records = {k: np.asarray(jax.device_get(v))[:steps, 0] for k, v in result.pop("records").items()}
    return records, result, env


def bar_means(x: np.ndarray, n: int) -> np.ndarray:
    """Means of consecutive blocks of ``n`` steps (the last block may be shorter)."""
    return np.array([x[i : i + n].mean() for i in range(0, len(x), n)])


def plot(path, rec: dict, dt: float, args, title: str) -> None:
    plt = cli.pyplot()
    t = np.arange(len(rec["nni"])) * dt
    fig, axes = plt.subplots(4, 1, figsize=(7, 8), sharex=True)
    for ax in axes:
        ax.axvspan(args.push_time, args.push_time + 0.025, color="red", alpha=0.25, lw=0)
    for i, name in enumerate("xyz"):
        axes[0].plot(t, rec["gravity"][:, i], label=f"g_{name}")
    axes[0].set_ylabel("gravity, torso frame")
    axes[1].plot(t, rec["nni"], color="k")
    axes[1].set_ylabel("NNI")
    axes[2].plot(t, rec["foot_force"][:, 1], label="left")
    axes[2].plot(t, rec["foot_force"][:, 0], label="right")
    axes[2].set_ylabel("foot force / m g")
    n = args.bar_steps
    tb = np.arange(0, len(t), n) * dt
    bottom = np.zeros(len(tb))
    for g in GROUPS:
        m = bar_means(rec[f"nni_{g}"], n) / len(GROUPS)  # stacked so that the bars add up to the mean of the groups
        axes[3].bar(tb, m, width=n * dt, bottom=bottom, align="edge", label=g)
        bottom += m
    axes[3].set_ylabel(f"NNI per group ({n}-step means)")
    axes[3].set_xlabel("time (s)")
    for ax in (axes[0], axes[2], axes[3]):
        ax.legend(fontsize=7, loc="upper left")
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def execute(args, prepared) -> int:
    out, model, scenario = prepared
    cli.start(args, out)
    rec, result, env = record_episode(model, scenario, args)
    dt = env.dt
    if args.video:
        render.write_video(env, rec["qpos"], out / "behaviour.mp4", args)
    steps = len(rec["nni"])
    rows = [
        {
            "t_s": i * dt,
            **{f"gravity_{a}": rec["gravity"][i, j] for j, a in enumerate("xyz")},
            "nni": rec["nni"][i],
            "foot_force_right": rec["foot_force"][i, 0],
            "foot_force_left": rec["foot_force"][i, 1],
            **{f"nni_{g}": rec[f"nni_{g}"][i] for g in GROUPS},
        }
        for i in range(steps)
    ]
    cli.write_csv(out / "behaviour.csv", rows)
    k = int(round(args.push_time / dt))
    title = (
        f"{model.label} on {scenario}: {args.force:g} N push at {args.push_time:g} s towards {args.direction_deg:g} deg"
    )
    plot(out / "behaviour.png", rec, dt, args, title)
    after = rec["nni"][k : k + int(round(0.5 / dt))]
    summary = {
        "model": model.label,
        "scenario": scenario,
        "steps": steps,
        "seconds": steps * dt,
        "stood": bool(steps >= int(round(args.seconds / dt))),
        "push_step": k,
        "nni_mean_before_push": float(rec["nni"][:k].mean()) if k > 0 else None,
        "nni_peak_after_push": float(after.max()) if len(after) else None,
        "group_nni_after_push": {g: float(rec[f"nni_{g}"][k : k + int(round(0.5 / dt))].mean()) for g in GROUPS}
        if len(after)
        else None,
    }
    cli.emit(summary, out)
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    return cli.run(__doc__, Options, prepare, execute, argv)


if __name__ == "__main__":
    sys.exit(main())
