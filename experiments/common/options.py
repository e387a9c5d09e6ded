"""The keys of the experiment commands, declared once with ``ppo.settings.setting`` (default, rule, meaning).

Each command declares a frozen dataclass ``Options`` of its own keys on top of the blocks here that several commands
share (the episodes of an evaluation, where a command writes, the video frame); a command's own default of a shared
key is ``settings.like(Block, "key", default)``. ``experiments.common.cli.run`` builds the command's defaults, its
``--help`` (key, default, meaning, what is allowed) and every range check from that one declaration; a command's
``prepare`` checks only what no single key can say (paths, one key against another). ``ENV = True`` on a declaration:
the command takes ``env.<option>=<value>`` on top of each scenario's ``default_config()``.
"""

from __future__ import annotations

import dataclasses
from typing import Any, ClassVar, cast
from xml.etree import ElementTree

import ml_collections

from envs import constants, registry
from ppo.config import DEFAULT_COMPILATION_CACHE, MAX_SEED, RunOptions
from ppo.settings import NON_NEGATIVE as NON_NEGATIVE  # the commands' rules, re-exported
from ppo.settings import POSITIVE, boolean, choice, declared, floats, ints, like, rules, setting, text

SEED = ints(0, MAX_SEED)
ROBOT = tuple(registry.ROBOT_SCENARIOS)  # the scenarios with the robot (the paper's experiments, videos)


def scenario_or_run(doc: str = "the scenario to play (empty: the run's training scenario; l1 for the baseline)"):
    """The ``scenario`` key of a command that plays a trained run: a robot scenario, or empty for the run's own."""
    return setting("", choice(ROBOT, empty="the run's training scenario"), doc)


# --- keys several commands share: each declared once here, a command's own default as the argument ---
def eval_envs(default: int = 0) -> Any:
    return setting(
        default,
        ints(0, special={0: "min(episodes, 8 on a CPU, 1000 on an accelerator)"}),
        "episodes played at once (one compiled program)",
    )


def chunk_seconds() -> Any:
    return setting(1.0, POSITIVE, "simulated seconds per jitted call (the progress granularity)")


def seed(default: int = 0) -> Any:
    return setting(default, SEED, "evaluation seed: the first episode's reset key (keep it apart from training seeds)")


def seed_index() -> Any:
    return setting(0, ints(0), "the seed of a num_seeds > 1 run to play (overridden by <run>@<i>)")


def progress() -> Any:
    return like(RunOptions, "progress", True)  # training's key: one declaration for every command


def compilation_cache() -> Any:
    return like(RunOptions, "compilation_cache", DEFAULT_COMPILATION_CACHE)


def episodes(default: int) -> Any:
    return setting(default, ints(1), "episodes per model (and per scenario or level)")


def max_seconds(default: float) -> Any:
    return setting(default, POSITIVE, "episode cap [s] (the paper's: 1000 s)")


def stochastic() -> Any:
    return setting(False, boolean(), "play the stochastic policy (sampled actions) instead of the mean")


def state() -> Any:
    return setting(
        "",
        text("a file path (empty: none)"),
        "where an evaluation paused by stop_after_seconds keeps its episodes; the same command resumes from it",
    )


def stop_after_seconds() -> Any:
    return setting(
        0.0,
        floats(0.0, special={0.0: "never"}),
        "pause before the chunk that would end past this many seconds of wall time (the last chunk's time as the "
        "estimate), the episodes in state=, exit code 75",
    )


def compact() -> Any:
    return setting(
        False,
        boolean(),
        "once no policy has more episodes in play than half its rows (rounded up), go on at that smaller batch "
        "(long caps on a GPU: the tail costs about what its alive episodes cost; the physics of another batch size "
        "may round otherwise, sampled actions draw other noise)",
    )


def compact_min_envs() -> Any:
    return setting(
        0,
        ints(1, special={0: "by backend: 256 on an accelerator (a smaller batch steps no faster), 8 on a CPU"}),
        "compact's floor: the batch never halves below this many envs, all policies together (each size compiles once)",
    )


def out(default: str, what: str = "the folder the command writes") -> Any:
    return setting(default, text("a path you can write"), what)


def path(default: str = "baseline") -> Any:
    return setting(
        default,
        text("a run, its checkpoints/ or a step folder, a policy folder, <run>@<i>, or baseline (the kernel alone)"),
        "the policy to play",
    )


def paths(default: str = "baseline") -> Any:
    return setting(
        default,
        text("comma-separated runs, policy folders, <run>@<i> or baseline (the kernel alone)"),
        "the policies to play, one row or curve each",
    )


@dataclasses.dataclass(frozen=True)
class Playing:
    """How a command plays policies: parallel episodes, reset seeds, progress, the compile cache, env options."""

    ENV: ClassVar[bool] = True
    eval_envs: int = eval_envs()
    chunk_seconds: float = chunk_seconds()
    seed: int = seed()
    seed_index: int = seed_index()
    progress: bool = progress()
    compilation_cache: str = compilation_cache()


def frame_limits() -> dict[str, int | float]:
    """The largest ``fps`` (one frame per control step) and frame size (the scenes' offscreen buffer,
    ``<visual><global offwidth offheight>``; all scenes share it) a video can have."""
    visual = ElementTree.parse(constants.SCENE_XML["flat"]).getroot().find("visual/global")
    assert visual is not None  # xml/scene_*.xml have it
    return {
        "fps": 1.0 / constants.CONTROL_DT,
        "width": int(cast(str, visual.get("offwidth"))),
        "height": int(cast(str, visual.get("offheight"))),
    }


_LIMITS = frame_limits()


@dataclasses.dataclass(frozen=True)
class Video:
    """The frame and camera of every command that writes a video."""

    fps: int = setting(30, ints(1, int(_LIMITS["fps"])), "frames per second (at most one per control step)")
    width: int = setting(640, ints(1, cast(int, _LIMITS["width"])), "frame width [px] (the scenes' offscreen buffer)")
    height: int = setting(480, ints(1, cast(int, _LIMITS["height"])), "frame height [px]")
    distance: float = setting(2.2, POSITIVE, "camera distance from the pelvis [m]")
    azimuth: float = setting(150.0, floats(), "camera azimuth [deg]")
    elevation: float = setting(-15.0, floats(), "camera elevation [deg]")


def defaults(options: type) -> ml_collections.ConfigDict:
    """A declaration's keys and defaults as a ConfigDict (``env`` last where the command takes env options)."""
    c = ml_collections.ConfigDict()
    for f in declared(options):
        c[f.name] = f.default
    if getattr(options, "ENV", False):
        c.env = ml_collections.ConfigDict()
    return c


def docs(options: type) -> dict[str, str]:
    """key -> its meaning and what is allowed (the --help text)."""
    out = {f.name: f"{f.metadata['doc']} [{f.metadata['rule'].allowed}]" for f in declared(options)}
    if getattr(options, "ENV", False):
        out["env.<option>"] = "an env option on top of the scenario's default_config() (e.g. env.push.enabled=false)"
    return out


def check(options: type, args: ml_collections.ConfigDict) -> None:
    """Every key's rule, in declaration order (ValueError, one line, for the first value outside its rule)."""
    for name, rule in rules(options).items():  # ppo.settings.rules
        rule.check(name, args[name])


def markdown() -> str:
    """docs/settings.md: every command's keys with their default, what is allowed and their meaning, from the
    declarations (``python -m experiments.common.options > docs/settings.md``; a test checks the file is current)."""
    import importlib

    import experiments
    from experiments.common import cli
    from experiments.common import run_config as cfg_lib
    from ppo.presets import describe

    lines = [
        "# Settings",
        "",
        "Every key of every command, generated from its declaration (`ppo.settings.setting`: default, rule,",
        "meaning) by `python -m experiments.common.options > docs/settings.md`; a test fails when this page and the",
        "code differ.",
        "Why the learning defaults are what they are: [learning.md](learning.md#the-defaults-and-why) (the evidence:",
        "[ablations.md](ablations.md)). `env.<option>=<value>` keys (where a command takes them) are the scenario's",
        "`default_config()` (`envs/`); the one default of the policy rate is `env.action_repeat=4` (50 Hz,",
        "`envs.base.default_config`).",
    ]
    for name in experiments.COMMANDS:
        module = importlib.import_module(name)
        train = name == "experiments.train"
        decls = cfg_lib.SETTINGS if train else (module.Options,)
        values = dict(cli.help_keys(cfg_lib.default_config("gpu") if train else defaults(decls[0])))
        lines += ["", f"## `python -m {name}`", ""]
        if train:
            scale = ", ".join(f"`{k}={v}`" for k, v in cfg_lib.CPU_SCALE.items())
            lines += [f"Defaults on an accelerator; on a CPU: {scale}.", ""]
            lines += ["Presets (`preset=<name>`, `ppo.presets`; `key=value` beside one wins):", ""]
            lines += [f"- `{name}`: {text}" for name, text in describe()]
            lines += [""]
        lines += ["| key | default | allowed | meaning |", "|---|---|---|---|"]
        for d in decls:
            for f in declared(d):
                cell = f"`{values[f.name]}`" if values[f.name] else "(empty)"
                row = (f"`{f.name}`", cell, f.metadata["rule"].allowed, f.metadata["doc"])
                lines.append("| " + " | ".join(c.replace("|", "\\|") for c in row) + " |")
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    print(markdown(), end="")
