"""What the experiment commands play: a trained run (any checkpoint, any seed of a ``num_seeds`` run) or the kernel
alone (``path=baseline``), in a scenario env built from the run's own env options plus the command's.

``load(path, seed_index)`` reads a checkpoint once; ``Model.env(scenario, overrides)`` builds the env (a scenario other
than the training one starts from that scenario's defaults); ``Model.act(env, stochastic)`` gives the
``ppo.evaluation.Act`` and ``Model.act_args`` its traced arguments. Every bad input raises ``ConfigError`` (one line).
"""

from __future__ import annotations

import dataclasses
import json
import sys
from pathlib import Path
from typing import Any, cast

import jax

from envs import registry
from envs.base import flatten_options
from experiments.common import brax_runs, run_config
from experiments.common.run_config import ConfigError
from ppo import checkpoint as ckpt_lib
from ppo import evaluation
from ppo import policy as policy_lib

BASELINE = "baseline"
# env options that belong to the policy, not to the scene: carried from the training run to every scenario it plays
POLICY_ENV_KEYS = ("action_repeat", "action_filter", "privileged_obs")  # privileged_obs: the normaliser's size


@dataclasses.dataclass
class Model:
    path: str
    label: str  # "baseline", or the run dir's name (with the seed for num_seeds > 1)
    train_cfg: dict | None  # the run's config.json (None: the kernel alone)
    act_args: Any  # (policy params, normaliser) or () for the kernel alone
    meta: dict
    seed_index: int = 0  # which seed of a num_seeds run
    typed: str = ""  # the path as the user typed it (with its ``@<i>``), for messages; "" where it is ``path``

    @property
    def given(self) -> str:
        return self.typed or self.path

    @property
    def is_baseline(self) -> bool:
        return self.train_cfg is None

    @property
    def scenario(self) -> str:
        return "l1" if self.train_cfg is None else self.train_cfg["scenario"]

    def env(self, scenario: str = "", overrides: dict[str, Any] | None = None):
        """The scenario env (default: the training one, with the run's env options) with ``overrides`` on top."""
        scenario = scenario or self.scenario
        options = self.env_options(scenario, overrides)
        if scenario not in registry.SCENARIOS:
            raise ConfigError(f"scenario={scenario!r} is unknown; allowed: {', '.join(registry.SCENARIOS)}")
        try:
            env = registry.make_env(scenario, **options)
        except (TypeError, ValueError, KeyError) as e:
            raise ConfigError(f"make_env({scenario!r}) rejected {options}: {str(e).splitlines()[0]}") from None
        sizes = (self.meta.get("obs_size"), self.meta.get("action_size"))
        if self.train_cfg is not None and None not in sizes and sizes != (env.observation_size, env.action_size):
            raise ConfigError(
                f"path={self.path!r} was trained on {self.train_cfg['scenario']!r} ({sizes[0]} "
                f"observations, {sizes[1]} actions); scenario={scenario!r} has {env.observation_size} "
                f"and {env.action_size}; allowed: a scenario of the same sizes"
            )
        return env

    def env_options(self, scenario: str, overrides: dict[str, Any] | None = None) -> dict[str, Any]:
        """The env options ``scenario`` is built with: the run's own in its training scenario, only its
        ``POLICY_ENV_KEYS`` (how the policy acts) in another; ``overrides`` on top."""
        saved = {} if self.train_cfg is None else flatten_options(self.train_cfg.get("env", {}))
        if scenario != self.scenario:
            saved = {k: v for k, v in saved.items() if k in POLICY_ENV_KEYS}
        return {**saved, **(overrides or {})}

    def act(self, env, stochastic: bool = False):
        """The ``ppo.evaluation.Act`` of the kernel alone, or of the networks of the checkpoint's own spec
        (``ppo.policy``; a checkpoint read in the current format has one)."""
        if self.is_baseline:
            return evaluation.zero_act(env)
        if self.meta["network"].get("kind") == brax_runs.TRAINER:
            return brax_runs.act(env, cast(dict, self.train_cfg), stochastic)
        spec = self.meta["network"]
        return evaluation.network_act(env, policy_lib.networks_from_spec(spec), spec["obs_clip"], stochastic)


def load(path: str, seed_index: int = 0, baseline: bool = True) -> Model:
    """A run dir / policy folder / checkpoints dir / step dir, or ``baseline`` (where ``baseline``: a command that
    needs a trained policy refuses it); ``<path>@<i>`` picks seed i of a num_seeds run (over ``seed_index``)."""
    allowed = "a run dir, <run>@<i>, a policy folder (experiments.export)" + (
        ", a checkpoint or 'baseline'" if baseline else " or a checkpoint"
    )
    if not path:
        raise ConfigError(f"path= is required; allowed: {allowed}")
    typed = path
    if "," in path:
        raise ConfigError(
            f"path={typed!r} names {len(path.split(','))} policies; allowed: one ({allowed}; experiments.evaluate "
            "takes several)"
        )
    head, sep, tail = path.rpartition("@")
    if sep and tail.isdigit():
        path, seed_index = head, int(tail)
    if path == BASELINE:
        if not baseline:
            raise ConfigError(f"path=baseline has no trained policy; allowed: {allowed}")
        return Model(path, BASELINE, None, (), {}, seed_index, typed)
    brax_run = brax_runs.run_dir_of(path)
    if brax_run is not None:  # a run of experiments.brax_train: one seed
        if seed_index != 0:
            named = f"path={typed!r}: seed {seed_index}" if typed != path else f"seed_index={seed_index}"
            raise ConfigError(f"{named} is out of range; allowed: 0 (a Brax run has one seed)")
        act_args, meta, config = brax_runs.load(path, brax_run)
        return Model(str(path), brax_run.name, config, act_args, meta, 0, typed)
    try:
        policy, normalizer, meta = ckpt_lib.load_policy(
            path, warn=lambda m: print(m, file=sys.stderr), make_env=run_config.saved_env
        )
    except FileNotFoundError as e:
        raise ConfigError(f"path={typed!r}: {e}; allowed: {allowed}") from None
    except ckpt_lib.FormatError as e:  # one line naming the step, the version found and the ones this code reads
        raise ConfigError(f"path={typed!r}: {e}") from None
    train_cfg = meta["config"]
    num_seeds = int(train_cfg.get("num_seeds", 1))
    if not 0 <= seed_index < num_seeds:
        named = f"path={typed!r}: seed {seed_index}" if typed != path else f"seed_index={seed_index}"
        raise ConfigError(
            f"{named} is out of range; allowed: 0..{num_seeds - 1} (the run trained num_seeds={num_seeds})"
        )
    if num_seeds > 1:
        policy, normalizer = jax.tree.map(lambda x: x[seed_index], (policy, normalizer))
    p = Path(path).absolute()
    run = p if (p / "checkpoints").is_dir() else next((q for q in p.parents if (q / "checkpoints").is_dir()), p)
    label = run.name + (f"/seed{seed_index}" if num_seeds > 1 else "")
    return Model(
        path=str(path),
        label=label,
        train_cfg=train_cfg,
        act_args=(policy, normalizer),
        meta=meta,
        seed_index=seed_index,
        typed=typed,
    )


def default_envs() -> int:
    """Parallel episodes of one round: 8 on CPU, 1000 on an accelerator."""
    return 8 if jax.default_backend() == "cpu" else 1000


ARCH_KEYS = ("hidden_sizes", "activation", "obs_clip", "tie_log_std", "min_std", "init_std", "action_size", "trainer")
ARCH_KEYS += brax_runs.NETWORK_KEYS  # a Brax run's networks (experiments.brax_train)
_PLAYERS: dict[str, Any] = {}


def player_key(
    model: Model, scenario: str, overrides, num_envs: int, chunk_seconds: float, stochastic: bool, record_name: str
) -> str:
    """What a compiled player depends on: the scenario, its env options, the network architecture and the sizes."""
    arch = (
        "baseline"
        if model.is_baseline
        else json.dumps(
            {
                k: (cast(dict, model.train_cfg) | {"action_size": model.meta.get("action_size")}).get(k)
                for k in ARCH_KEYS
            }
        )
    )
    options = model.env_options(scenario or model.scenario, overrides)
    return json.dumps(
        [
            scenario or model.scenario,
            sorted(options.items(), key=str),
            arch,
            num_envs,
            chunk_seconds,
            stochastic,
            record_name,
        ],
        default=str,
    )


def player(
    model: Model,
    scenario: str,
    overrides: dict[str, Any] | None,
    num_envs: int,
    chunk_seconds: float,
    stochastic: bool = False,
    record: Any = None,
    record_name: str = "",
):
    """(env, ``ppo.evaluation.EpisodePlayer``) for ``model`` in ``scenario``; models of one architecture in the same env
    share one player (one compile per process: the params are traced arguments)."""
    env = model.env(scenario, overrides)
    key = player_key(model, scenario, overrides, num_envs, chunk_seconds, stochastic, record_name)
    if key not in _PLAYERS:
        chunk = max(1, int(round(chunk_seconds / env.dt)))
        _PLAYERS[key] = (env, evaluation.make_player(env, model.act(env, stochastic), num_envs, chunk, record))
    return _PLAYERS[key]


def check_stackable(
    models: list[Model], scenario: str, overrides: dict[str, Any] | None, chunk_seconds: float, stochastic: bool
) -> None:
    """``ConfigError`` unless the models can share one stacked program (``stacked_player``): no baseline, one
    scenario (given, or the same training one), one architecture and one env; names the first that differs."""
    if any(m.is_baseline for m in models):
        raise ConfigError("path=baseline is evaluated alone; allowed: several trained runs, or baseline by itself")
    if not scenario and len({m.scenario for m in models}) > 1:
        paths = ",".join(m.given for m in models)
        raise ConfigError(f"path={paths!r} mixes training scenarios; allowed: pass scenario=, or one path")
    key = player_key(models[0], scenario, overrides, 1, chunk_seconds, stochastic, "")
    for m in models[1:]:
        if player_key(m, scenario, overrides, 1, chunk_seconds, stochastic, "") != key:
            raise ConfigError(
                f"path={m.given!r} differs from path={models[0].given!r} in its network or env options; allowed: runs "
                "of one architecture and env, or one path per call"
            )


def stacked_player(
    models: list[Model],
    scenario: str,
    overrides: dict[str, Any] | None,
    num_envs: int,
    chunk_seconds: float,
    stochastic: bool = False,
):
    """(env, ``EpisodePlayer`` of K = len(models) stacked policies, their stacked ``act_args``): K trained models of one
    architecture in one env, each on the same ``num_envs`` episodes, in one program (``ppo.evaluation.stacked_act``).
    Models that cannot share it raise ``ConfigError`` (``check_stackable``)."""
    check_stackable(models, scenario, overrides, chunk_seconds, stochastic)
    first = models[0]
    env = first.env(scenario, overrides)
    chunk = max(1, int(round(chunk_seconds / env.dt)))
    player_k = evaluation.make_player(env, first.act(env, stochastic), num_envs, chunk, policies=len(models))
    args = jax.tree.map(lambda *x: jax.numpy.stack(x), *[m.act_args for m in models])
    return env, player_k, args
