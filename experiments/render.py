"""Videos of deterministic episodes, rendered with ``mujoco.Renderer`` from the MJX states.

    python -m experiments.render path=runs/l2_sym0.5 scenario=l2 seconds=10 out=results/videos/l2_sym.mp4
    python -m experiments.render path=baseline scenario=t1 seconds=5 width=320 height=240

The episode (deterministic policy, the scenario's pushes) runs through the same compiled episode player as the
evaluations, recording the MJX ``qpos`` of every control step; frames at ``fps`` are then rendered on the host from a
``mujoco.MjData`` with that ``qpos``, with a camera that follows the pelvis, and written as H.264 mp4 through the
ffmpeg of ``imageio-ffmpeg``. The episode stops when the robot falls (plus ``tail_seconds`` of the fall).

Rendering needs an OpenGL backend: ``MUJOCO_GL=egl`` on an NVIDIA GPU machine (the driver's EGL) or a Linux machine with
Mesa's EGL (``apt-get install libegl1 libegl-mesa0``), ``MUJOCO_GL=osmesa`` on a CPU machine without EGL
(``apt-get install libosmesa6``); unset, the first of the two this machine has is used. Frames are rendered in a child
process (``experiments.common.video``), which ends with its parent. Writes the mp4 (``out=``, default
``results/videos/<model>_<scenario>.mp4``) and one JSON line (frames, seconds played, whether the robot fell).
"""

from __future__ import annotations

import dataclasses
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from experiments.common import cli, options
from experiments.common.run_config import ConfigError
from ppo.settings import setting

if TYPE_CHECKING:
    from envs.base import ComanEnv


@dataclasses.dataclass(frozen=True)
class Options(options.Video, options.Playing):
    path: str = options.path()
    scenario: str = options.scenario_or_run()
    seconds: float = setting(10.0, options.POSITIVE, "the video's length [s] (shorter where the robot falls)")
    tail_seconds: float = setting(0.5, options.NON_NEGATIVE, "shown after a fall [s]")
    stochastic: bool = options.stochastic()
    out: str = options.out("", "the .mp4 to write (empty: results/videos/<model>_<scenario>.mp4)")


def defaults():
    return options.defaults(Options)


def video_path(args, model, scenario: str) -> Path:
    if args.out:
        path = Path(args.out)
        if path.suffix != ".mp4":
            raise ConfigError(f"out={args.out!r} does not end in .mp4; allowed: a path/to/file.mp4")
    else:
        path = Path("results/videos") / f"{model.label.replace('/', '_')}_{scenario}.mp4"
    cli.out_file(str(path))  # a refusal quotes the path as given
    if not path.absolute().parent.exists():
        print(f"note: the folder {path.parent} does not exist; it is created for the video", file=sys.stderr)
    return path


def prepare(args):
    from experiments.common import models as model_lib

    model = model_lib.load(args.path, args.seed_index)
    robot = options.ROBOT
    if not args.scenario and model.scenario not in robot:  # the toy has no robot to draw
        raise ConfigError(
            f"path={args.path!r} was trained on {model.scenario!r}, which has nothing to render; allowed: a run of "
            f"one of {', '.join(robot)}"
        )
    scenario = args.scenario or model.scenario
    return model, scenario, video_path(args, model, scenario)


def qpos_record(state, action):
    del action
    return {"qpos": state.pipeline_state.qpos}


def play(model, scenario: str, args, overrides: dict | None = None, push=None) -> tuple[ComanEnv, np.ndarray, int, int]:
    """(env, qpos [T, nq], steps lived, cap in steps) of one deterministic episode, ``tail_seconds`` past a fall."""
    import jax

    from experiments.common import models as model_lib
    from ppo import evaluation

    env, player = model_lib.player(
        model,
        scenario,
        {**cli.cfg_lib.env_overrides(args), **(overrides or {})},
        1,
        args.chunk_seconds,
        args.stochastic,
        record=qpos_record,
        record_name="qpos",
    )
    max_steps = int(round(args.seconds / env.dt))
    extra = int(round(args.tail_seconds / env.dt))
    result = evaluation.run_episodes(
        player,
        model.act_args,
        1,
        max_steps,
        args.seed,
        overrides=(lambda r: {"push": push}) if push is not None else None,
        progress=args.progress,
        desc=f"play {model.label} on {scenario}",
    )
    lived = int(result["length"][0])
    qpos = np.asarray(jax.device_get(result["records"]["qpos"]))[:, 0]
    return env, qpos[: min(len(qpos), lived + extra, max_steps)], lived, max_steps


def write_video(env, qpos: np.ndarray, path: Path, args) -> int:
    """Renders ``qpos`` [T, nq] (one row per control step) at ``args.fps``; returns the number of frames.
    The rendering runs in a child process (``experiments.common.video`` says why)."""
    from experiments.common import video

    return video.write_video(env.mj_model, qpos, env.dt, path, args)


def execute(args, prepared) -> int:
    model, scenario, path = prepared
    cli.cfg_lib.enable_compilation_cache(args.compilation_cache)
    env, qpos, lived, cap = play(model, scenario, args)
    frames = write_video(env, qpos, path, args)
    cli.emit(
        {
            "video": str(path),
            "model": model.label,
            "scenario": scenario,
            "frames": frames,
            "seconds_lived": lived * env.dt,
            "fell": bool(lived < cap),
        }
    )
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    return cli.run(__doc__, Options, prepare, execute, argv)


if __name__ == "__main__":
    sys.exit(main())
