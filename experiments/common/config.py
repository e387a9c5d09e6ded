"""Training configuration: an ``ml_collections.ConfigDict`` of defaults that fit the device, and a small key=value
override layer with one-line errors.

``default_config()`` gives a CPU smoke configuration (8 envs, ~16k steps, minutes) when ``jax.default_backend()`` is
``cpu`` and the full-scale one otherwise (4096 envs x 16 steps, 8 minibatches of 8192 samples -- the paper's batch --,
4 epochs, 50M steps, episodes capped at 4000 steps = 20 s at 200 Hz). ``env.<name>=<value>`` keys are passed to
``envs.registry.make_env`` as overrides (values parsed as JSON, else kept as strings). Periods (``eval_every``,
``checkpoint_every``) count training iterations.
"""

from __future__ import annotations

import ast
import json
import math
import sys
from typing import Any, Callable, Sequence

import ml_collections

from ppo import networks as _networks
from ppo import symmetry as _symmetry
from ppo import train as _train

# keys that may differ from the saved config when resuming (everything else must match, so resume is exact)
RESUME_MUTABLE: frozenset[str] = frozenset(
    {"resume", "run_dir", "total_steps", "stop_after_steps", "eval_every", "eval_envs", "checkpoint_every",
     "keep_checkpoints", "iters_per_call", "progress", "distributed", "coordinator_address", "num_processes",
     "process_id", "compilation_cache"}
)
ACTIVATIONS: tuple[str, ...] = tuple(_networks.ACTIVATIONS)  # the networks' own table
MATMUL_PRECISIONS = ("default", "high", "highest")
MAX_STEPS = _train.MAX_STEPS


# CLI keys that are ppo.train.PPOConfig fields, under the field's own name (the scale keys num_envs ... reset_refresh
# too, whose defaults here depend on the device)
SCALE_KEYS: tuple[str, ...] = ("num_envs", "total_steps", "unroll_length", "num_minibatches", "num_epochs",
                               "episode_length", "reset_refresh")
PPO_KEYS: tuple[str, ...] = (
    "learning_rate", "final_learning_rate", "lr_schedule", "desired_kl", "max_grad_norm", "separate_grad_clip", "discount", "gae_lambda", "clip_eps", "dual_clip", "mirror_logprob",
    "mirror_weight_clip", "mirror_loss_coef", "tie_log_std", "min_std", "vf_coef", "ent_coef", "reward_scaling",
    "normalize_value", "normalize_advantage", "normalize_observations", "sym_normalization", "obs_clip", "hidden_sizes",
    "value_hidden_sizes", "activation", "init_std", "init_std_params", "num_seeds",
    "sym_ratio",
)
# keys that runs saved before 2026-12-15 (sixth session) used for PPOConfig fields; from_saved reads them
RENAMED: dict[str, str] = {"lr": "learning_rate", "lr_end": "final_learning_rate", "minibatches": "num_minibatches",
                           "epochs": "num_epochs"}
MIRROR_LOGPROB: tuple[str, ...] = _symmetry.MIRROR_LOGPROB


def _ppo_default(field: str) -> Any:
    import dataclasses

    from ppo.train import PPOConfig

    return {f.name: f.default for f in dataclasses.fields(PPOConfig)}[field]


DEFAULT_COMPILATION_CACHE = "~/.cache/hybrid-locomotion/jax"


def enable_compilation_cache(path: str) -> None:
    """Points JAX's persistent compilation cache at ``path`` (``~`` expanded; "" leaves it off). Compiles of at least
    1 s are stored, so a repeated command loads its executables instead of compiling them."""
    if not path:
        return
    import os

    import jax

    jax.config.update("jax_compilation_cache_dir", os.path.expanduser(path))
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 1.0)


class ConfigError(ValueError):
    """A bad override; ``str(err)`` is the one line shown to the user."""


def default_config(backend: str | None = None) -> ml_collections.ConfigDict:
    """Defaults for ``backend`` (default: ``jax.default_backend()``)."""
    if backend is None:
        import jax

        backend = jax.default_backend()
    cpu = backend == "cpu"
    c = ml_collections.ConfigDict()
    c.scenario = "l1"
    c.seed = 0
    # --- scale ---
    c.num_envs = 8 if cpu else 4096
    c.total_steps = 16_384 if cpu else 50_000_000
    c.unroll_length = 32 if cpu else 16
    c.num_minibatches = 4 if cpu else 8
    c.num_epochs = 4
    c.episode_length = 1000 if cpu else 4000  # control steps before truncation (200 Hz: 5 s / 20 s)
    c.reset_refresh = 16  # redraw the auto-reset pool every this many steps (0: a fresh reset whenever an env ends)
    # --- PPO: defaults are ppo.train.PPOConfig's (the one source), under its field names ---
    for key in PPO_KEYS:
        c[key] = _ppo_default(key)
    c.sym_ratio = 0.5  # the paper's preferred ratio (1/2), the CLI's default (PPOConfig's is 0: no augmentation)
    # --- run ---
    c.iters_per_call = 8 if cpu else 10
    c.eval_every = 32 if cpu else 50
    c.eval_envs = 8 if cpu else 128
    c.checkpoint_every = 32 if cpu else 50
    c.keep_checkpoints = 3
    c.run_dir = ""
    c.resume = False
    c.stop_after_steps = 0
    c.progress = True
    # float32 matmuls at full precision (no TF32 on GPUs, for the MJX solver and the networks alike: google-deepmind/mujoco_playground README)
    c.matmul_precision = "highest"
    # JAX's persistent compilation cache: a second run of the same configuration skips most of its compile ("": off)
    c.compilation_cache = DEFAULT_COMPILATION_CACHE
    # --- multi-host (jax.distributed.initialize; empty/-1: auto-detect from the cluster environment) ---
    c.distributed = False
    c.coordinator_address = ""
    c.num_processes = -1
    c.process_id = -1
    c.env = ml_collections.ConfigDict()
    return c


# ---- validation: key -> (predicate, what is allowed) ------------------------------------------------------------
# PPOConfig's fields are checked by ppo.train.FIELD_RULES (the dataclass checks them too); the run keys here.
RUN_RULES: dict[str, tuple[Callable[[Any], bool], str]] = {
    "matmul_precision": (lambda v: v in MATMUL_PRECISIONS, "one of " + ", ".join(MATMUL_PRECISIONS)),
    "iters_per_call": (_train.in_range(1, None), "an int >= 1"),
    "eval_every": (_train.in_range(0, None), "an int >= 0 (iterations; 0: off)"),
    "eval_envs": (_train.in_range(1, None), "an int >= 1"),
    "checkpoint_every": (_train.in_range(0, None), "an int >= 0 (iterations; 0: only at the end)"),
    "keep_checkpoints": (_train.in_range(1, None), "an int >= 1"),
    "stop_after_steps": (_train.in_range(0, MAX_STEPS), "an int >= 0 (0: run to total_steps)"),
    "seed": (_train.in_range(0, 2**31 - 1), f"an int in [0, {2**31 - 1}]"),
}
RULES: dict[str, tuple[Callable[[Any], bool], str]] = {**_train.FIELD_RULES, **RUN_RULES}


def _type_name(default: Any) -> str:
    return {bool: "a bool (true/false)", int: "an int", float: "a float", str: "a string",
            tuple: "a comma-separated list of ints"}[type(default)]


def parse_value(key: str, raw: str, default: Any) -> Any:
    """Parses ``raw`` to the type of ``default``; raises ``ConfigError`` naming the key."""
    allowed = RULES.get(key, (None, _type_name(default)))[1]
    err = ConfigError(f"{key}={raw!r} is not {_type_name(default)}; allowed: {allowed}")
    text = raw.strip()
    if isinstance(default, bool):
        low = text.lower()
        if low in ("1", "true", "yes", "on"):
            return True
        if low in ("0", "false", "no", "off"):
            return False
        raise err
    if isinstance(default, int):
        try:
            return int(text)
        except ValueError:
            try:
                f = float(text)  # accept 5e7
            except ValueError:
                raise err from None
            if math.isfinite(f) and f == int(f):
                return int(f)
            raise err from None
    if isinstance(default, float):
        try:
            value = float(text)
        except ValueError:
            raise err from None
        if not math.isfinite(value):
            raise err
        return value
    if isinstance(default, tuple):
        parts = [p for p in text.strip("[]()").replace(" ", "").split(",") if p]
        try:
            return tuple(int(p) for p in parts)
        except ValueError:
            raise err from None
    return text


def _parse_env_value(raw: str) -> Any:
    """JSON (``true``, ``[900, 900]``), else a Python literal (``(900, 900)``), else the string itself."""
    try:
        return json.loads(raw)
    except json.JSONDecodeError:
        pass
    try:
        return ast.literal_eval(raw)
    except (ValueError, SyntaxError):
        return raw


def env_overrides(config: ml_collections.ConfigDict) -> dict[str, Any]:
    """The ``env.*`` overrides of a config as flat dotted keys (``{'push.force': (900, 900)}``)."""
    from envs.base import flatten_options

    return flatten_options(config.env.to_dict())


def split_args(argv: Sequence[str]) -> list[tuple[str, str]]:
    """``['a=1', 'b=x']`` -> ``[('a', '1'), ('b', 'x')]``; an argument without '=' is an error; a key given twice
    with different values is named in a one-line note (the last value counts)."""
    pairs, seen = [], {}
    for arg in argv:
        key, sep, value = arg.partition("=")
        if not sep or not key:
            raise ConfigError(f"argument {arg!r} is not key=value; run with --help for the keys")
        key = key.strip()
        if key in seen and seen[key] != value:  # defaults-then-override scripts stay usable, but not silently
            print(f"note: {key} is given twice ({key}={seen[key]!r}, then {key}={value!r}); the last one counts",
                  file=sys.stderr)
        seen[key] = value
        pairs.append((key, value))
    return pairs


def unknown_key(key: str, known: Sequence[str]) -> ConfigError:
    """The one-line error for an unknown key: the closest known keys first, else a pointer to ``--help``."""
    import difflib

    close = difflib.get_close_matches(key, list(known), n=3, cutoff=0.6)
    hint = f"did you mean {' or '.join(close)}?" if close else "run with --help for the keys"
    return ConfigError(f"unknown key {key!r}; {hint}")


def apply_overrides(config: ml_collections.ConfigDict, pairs: Sequence[tuple[str, str]]) -> ml_collections.ConfigDict:
    """Returns a copy of ``config`` with the overrides parsed and applied (types checked, not ranges)."""
    config = ml_collections.ConfigDict(config.to_dict())
    for key, raw in pairs:
        if key.startswith("env."):
            name = key[len("env."):]
            parts = name.split(".")
            if not all(p.isidentifier() for p in parts):
                raise ConfigError(f"{key!r} is not a valid env override; allowed: env.<name>[.<name>...]=<value>")
            node = config.env
            for p in parts[:-1]:
                if p not in node or not isinstance(node[p], ml_collections.ConfigDict):
                    node[p] = ml_collections.ConfigDict()
                node = node[p]
            node[parts[-1]] = _parse_env_value(raw)
            continue
        if key not in config or key == "env":
            raise unknown_key(key, [k for k in config.keys() if k != "env"])
        config[key] = parse_value(key, raw, config[key])
    return config


def validate(config: ml_collections.ConfigDict, scenarios: Sequence[str] | None) -> None:
    """Range and choice checks; ``scenarios``: the registry's names (None: not checked)."""
    if scenarios is not None and config.scenario not in scenarios:
        raise ConfigError(f"scenario={config.scenario!r} is unknown; allowed: {', '.join(scenarios)}")
    for key, (ok, allowed) in RUN_RULES.items():
        if not ok(config[key]):
            raise ConfigError(f"{key}={config[key]!r} is out of range; allowed: {allowed}")
    try:  # PPOConfig checks its own fields (ppo.train.FIELD_RULES) and their cross-constraints, in the same words
        ppo_config(config)
    except ValueError as e:
        raise ConfigError(str(e)) from None


def check_resume(saved: ml_collections.ConfigDict, resolved: ml_collections.ConfigDict) -> None:
    """On resume only ``RESUME_MUTABLE`` keys may differ from the saved config."""
    for key in resolved.keys():
        if key in RESUME_MUTABLE or key not in saved:
            continue
        a, b = saved[key], resolved[key]
        if isinstance(a, ml_collections.ConfigDict):
            a, b = a.to_dict(), b.to_dict()
        if a != b:
            raise ConfigError(f"{key} cannot change on resume (saved {a!r}, given {b!r}); allowed to change: "
                              + ", ".join(sorted(RESUME_MUTABLE)))


# what a run saved before these keys existed trained with (its config.json lacks them)
LEGACY_VALUES: dict[str, Any] = {
    "mirror_logprob": "recompute", "mirror_weight_clip": 1.0, "mirror_loss_coef": 0.0, "tie_log_std": False,
    "min_std": 6.7379e-3, "separate_grad_clip": False, "ent_coef": 0.0, "num_seeds": 1,
    "lr_schedule": "linear", "init_std_params": 0.0, "normalize_value": False,
}


def read_json(path) -> Any:
    """A JSON file's content; ``ConfigError`` naming the file when it cannot be read or parsed."""
    from pathlib import Path

    path = Path(path)
    try:
        return json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as e:
        reason = getattr(e, "strerror", None) or str(e).splitlines()[0][:100]
        raise ConfigError(f"{path} cannot be read as JSON ({reason}); allowed: the config.json a run wrote") from None


def from_saved(saved: dict[str, Any], backend: str | None = None) -> ml_collections.ConfigDict:
    """Rebuilds a ConfigDict from a saved ``config.json`` (lists back to tuples; ``RENAMED`` keys read under their
    new names; keys it predates get ``LEGACY_VALUES``, the values such a run trained with)."""
    saved = {RENAMED.get(key, key): value for key, value in saved.items()}
    config = default_config(backend)
    for key, value in LEGACY_VALUES.items():
        if key not in saved:
            config[key] = value
    if "value_hidden_sizes" not in saved and "hidden_sizes" in saved:
        config.value_hidden_sizes = tuple(saved["hidden_sizes"])
    for key, value in saved.items():
        if key == "env":
            config.env = ml_collections.ConfigDict(value)
        elif key in config:
            config[key] = tuple(value) if isinstance(config[key], tuple) else value
    return config


def to_json_dict(config: ml_collections.ConfigDict) -> dict[str, Any]:
    d = config.to_dict()
    d["hidden_sizes"] = list(d["hidden_sizes"])
    d["value_hidden_sizes"] = list(d["value_hidden_sizes"])
    return d


def ppo_config(config: ml_collections.ConfigDict):
    """The ``ppo.train.PPOConfig`` of a resolved config."""
    from ppo.train import PPOConfig

    fields = {key: config[key] for key in SCALE_KEYS + PPO_KEYS}
    fields["hidden_sizes"] = tuple(config.hidden_sizes)
    fields["value_hidden_sizes"] = tuple(config.value_hidden_sizes)
    return PPOConfig(**fields)
