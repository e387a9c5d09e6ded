"""``PPOConfig`` and ``RunOptions``: the one declaration of every training and run setting (default, range, meaning).

Each field is a ``setting(default, ok, allowed, doc)``: ``ok`` is the predicate the dataclass checks on construction,
``allowed`` and ``doc`` are the words the command line shows (``experiments.common.config`` builds its keys, ``--help``
and validation from these fields; its only edit is the CPU scale, a ``dataclasses.replace``). ``on_resume=True``
marks a setting that may change when a run is resumed (everything else must match the saved run, so resume is exact).

The defaults are the full scale for one accelerator, for the trainer's 50 Hz policy (``env.action_repeat=4``,
``experiments.common.config.TRAIN_ENV``): 4096 envs x 8 policy steps = 32,768 samples per iteration, 8 minibatches
of 4096 (half the paper's batch of 8192), 4 epochs, 12.5M policy steps (the paper's 50M control steps, Kasaei et
al. Sec. IV), episodes of 20 s. The learning settings are those of docs/learning.md's ablation (arm M): initial std
0.15 with a floor of 0.05 and no entropy bonus, the adaptive-KL learning rate of rsl_rl (``rsl_rl/algorithms/ppo.py``)
from 1e-3, PopArt value normalisation, gamma 0.99 and lambda 0.95 per policy step (a 2 s discount horizon at 50 Hz,
as 0.9975 is at the paper's 200 Hz), symmetric augmentation at the paper's ratio 1/2.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from typing import Any

from ppo import networks as nets
from ppo import symmetry as sym_lib

MAX_STEPS = 2**31 - 1  # the env step counter is int32
LR_SCHEDULES = ("linear", "adaptive")
# rsl_rl's adaptive-KL rule (rsl_rl/algorithms/ppo.py): lr / 1.5 when KL > 2 desired_kl, x 1.5 when KL < desired_kl / 2
ADAPTIVE_LR_FACTOR = 1.5
ADAPTIVE_LR_BOUNDS = (1e-5, 1e-2)

Rule = tuple[Callable[[Any], bool], str]  # (predicate, what is allowed, in words)


def in_range(lo: float | None, hi: float | None, lo_open: bool = False) -> Callable[[Any], bool]:
    """A predicate: lo <= v <= hi (lo < v with ``lo_open``); None: unbounded."""

    def ok(v: Any) -> bool:
        if lo is not None and (v <= lo if lo_open else v < lo):
            return False
        return hi is None or v <= hi

    return ok


def one_of(choices: tuple[str, ...]) -> Callable[[Any], bool]:
    return lambda v: v in choices


def layer_sizes(v: Any) -> bool:
    return len(v) >= 1 and all(h >= 1 for h in v)


def setting(default: Any, ok: Callable[[Any], bool], allowed: str, doc: str, on_resume: bool = False) -> Any:
    """A dataclass field with its range and meaning in ``metadata`` (see the module docstring)."""
    meta = {"ok": ok, "allowed": allowed, "doc": doc, "on_resume": on_resume}
    return dataclasses.field(default=default, metadata=meta)


def rules(cls: type) -> dict[str, Rule]:
    """field -> (predicate, allowed) of a dataclass declared with ``setting``."""
    return {f.name: (f.metadata["ok"], f.metadata["allowed"]) for f in dataclasses.fields(cls) if f.metadata}


def check_fields(obj: Any) -> None:
    """ValueError (one line, naming the value and what is allowed) for the first field outside its range."""
    for name, (ok, allowed) in rules(type(obj)).items():
        if not ok(getattr(obj, name)):
            raise ValueError(f"{name}={getattr(obj, name)!r} is out of range; allowed: {allowed}")


_INT = "an int >= 1"
MAX_SEED = 2**31 - 1
MATMUL_PRECISIONS = ("default", "high", "highest")
DEFAULT_COMPILATION_CACHE = "~/.cache/hybrid-locomotion/jax"


def anything(v: Any) -> bool:
    return True


def is_bool(v: Any) -> bool:
    return v in (True, False)


@dataclasses.dataclass(frozen=True)
class PPOConfig:
    """PPO hyper-parameters (static). Sizes are global (all devices together)."""

    # --- scale ---
    num_envs: int = setting(4096, in_range(1, None), _INT, "parallel envs per seed")
    unroll_length: int = setting(8, in_range(1, None), _INT, "env steps (policy steps) per env per iteration")
    num_minibatches: int = setting(8, in_range(1, None), _INT, "minibatches per epoch (divides num_envs*unroll_length)")
    num_epochs: int = setting(4, in_range(1, None), _INT, "passes over each iteration's samples")
    total_steps: int = setting(
        12_500_000,
        in_range(1, MAX_STEPS),
        f"an int in [1, {MAX_STEPS}]",
        "env steps (policy steps) per seed (the linear schedule's length); 12.5M at 50 Hz = the paper's 50M at 200 Hz",
        on_resume=True,
    )
    episode_length: int = setting(4000, in_range(1, None), _INT, "control steps (200 Hz) before truncation")
    reset_refresh: int = setting(
        16,
        in_range(0, None),
        "an int >= 0 (0: reset on demand)",
        "redraw the auto-reset pool every this many steps (envs.wrappers)",
    )
    num_seeds: int = setting(
        1, in_range(1, 1024), "an int in [1, 1024]", "independent seeds trained together, vmapped in one program"
    )
    # --- optimiser ---
    learning_rate: float = setting(
        1e-3,
        in_range(0.0, None, lo_open=True),
        "a float > 0",
        "the initial lr (adaptive) or the start of the linear decay",
    )
    final_learning_rate: float = setting(
        0.0, in_range(0.0, None), "a float >= 0", "end of the linear decay (lr_schedule=linear)"
    )
    value_learning_rate: float = setting(
        0.0,
        in_range(0.0, None),
        "a float >= 0 (0: the policy's)",
        "the critic's own constant Adam rate (0: the critic shares the policy's rate and schedule)",
    )
    lr_schedule: str = setting(
        "adaptive",
        one_of(LR_SCHEDULES),
        "one of " + ", ".join(LR_SCHEDULES),
        "adaptive: KL-driven (rsl_rl); linear: learning_rate -> final_learning_rate",
    )
    desired_kl: float = setting(
        0.01, in_range(0.0, None, lo_open=True), "a float > 0", "target approx KL per minibatch of lr_schedule=adaptive"
    )
    adam_eps: float = setting(1e-5, in_range(0.0, None, lo_open=True), "a float > 0", "Adam's epsilon")
    max_grad_norm: float = setting(1.0, in_range(0.0, None, lo_open=True), "a float > 0", "gradient-norm clip")
    separate_grad_clip: bool = setting(
        True, is_bool, "true or false", "clip actor and critic gradients each to max_grad_norm (else one global norm)"
    )
    # --- PPO objective ---
    discount: float = setting(
        0.99,
        in_range(0.0, 1.0, lo_open=True),
        "a float in (0, 1]",
        "gamma per policy step; 0.99 is a 2 s horizon at the trainer's 50 Hz policy (0.5 s at 200 Hz)",
    )
    gae_lambda: float = setting(0.95, in_range(0.0, 1.0), "a float in [0, 1]", "GAE lambda")
    clip_eps: float = setting(0.2, in_range(0.0, None, lo_open=True), "a float > 0", "PPO ratio clip")
    dual_clip: float = setting(
        3.0,
        lambda v: v == 0.0 or v > 1.0,
        "0 (off) or a float > 1",
        "bound on the objective of negative-advantage samples (ppo.losses)",
    )
    vf_coef: float = setting(0.5, in_range(0.0, None), "a float >= 0", "value-loss coefficient")
    ent_coef: float = setting(0.0, in_range(0.0, None), "a float >= 0", "entropy-bonus coefficient")
    reward_scaling: float = setting(
        1.0, in_range(0.0, None, lo_open=True), "a float > 0", "rewards are multiplied by this"
    )
    normalize_value: bool = setting(
        True, is_bool, "true or false", "PopArt value-target normalisation (ppo.value_norm)"
    )
    normalize_advantage: bool = setting(True, is_bool, "true or false", "advantages normalised over the whole batch")
    # --- symmetry (paper Sec. III-C; ppo.symmetry) ---
    sym_ratio: float = setting(
        0.5, in_range(0.0, 1.0), "a float in [0, 1]", "mirrored samples per original sample of a minibatch (paper: 1/2)"
    )
    mirror_logprob: str = setting(
        "copy",
        one_of(sym_lib.MIRROR_LOGPROB),
        "one of " + ", ".join(sym_lib.MIRROR_LOGPROB),
        "old log-prob of a mirrored sample: the original's (copy) or recomputed",
    )
    mirror_weight_clip: float = setting(
        0.0, in_range(0.0, None), "a float >= 0 (0: off)", "truncated importance weight of mirrored samples"
    )
    mirror_loss_coef: float = setting(
        1.0,
        in_range(0.0, None),
        "a float >= 0 (0: off)",
        "mirror loss on the mirrored samples (ppo.losses.mirror_loss)",
    )
    tie_log_std: bool = setting(
        True, is_bool, "true or false", "log-std = the mirror average of a free vector (needs mirror maps)"
    )
    sym_normalization: bool = setting(
        True, is_bool, "true or false", "observation statistics shared by mirrored observations"
    )
    # --- observations ---
    normalize_observations: bool = setting(True, is_bool, "true or false", "running mean/std observation normalisation")
    obs_clip: float = setting(
        5.0, in_range(0.0, None), "a float >= 0 (0: no clipping)", "clip of the normalised observations"
    )
    # --- networks ---
    hidden_sizes: tuple[int, ...] = setting(
        (64, 64), layer_sizes, "a comma-separated list of ints >= 1", "policy MLP layers"
    )
    value_hidden_sizes: tuple[int, ...] = setting(
        (64, 64), layer_sizes, "a comma-separated list of ints >= 1", "critic MLP layers"
    )
    activation: str = setting(
        "tanh", one_of(tuple(nets.ACTIVATIONS)), "one of " + ", ".join(nets.ACTIVATIONS), "hidden-layer activation"
    )
    init_std: float = setting(
        0.15,
        in_range(0.0, None, lo_open=True),
        "a float > 0",
        "initial policy std of every action (the joint residuals)",
    )
    init_std_params: float = setting(
        0.0,
        in_range(0.0, None),
        "a float >= 0 (0: init_std)",
        "initial std of the kernel-parameter actions (env.action_groups['params'])",
    )
    min_std: float = setting(
        0.05,
        in_range(0.0, None, lo_open=True),
        "a float > 0 (and <= init_std)",
        "floor on the policy std (exploration never dies out)",
    )

    def __post_init__(self):
        check_fields(self)
        for name in ("hidden_sizes", "value_hidden_sizes"):  # hashable: the config is a static jit argument
            object.__setattr__(self, name, tuple(getattr(self, name)))
        if self.min_std > self.init_std:
            raise ValueError(
                f"min_std={self.min_std!r} is above init_std={self.init_std!r}; allowed: min_std <= init_std"
            )
        lo, hi = ADAPTIVE_LR_BOUNDS
        if self.lr_schedule == "adaptive" and not lo <= self.learning_rate <= hi:
            raise ValueError(
                f"learning_rate={self.learning_rate!r} is outside the adaptive schedule's bounds; "
                f"allowed with lr_schedule=adaptive: [{lo:g}, {hi:g}]"
            )
        if self.init_std_params and self.min_std > self.init_std_params:
            raise ValueError(
                f"min_std={self.min_std!r} is above init_std_params={self.init_std_params!r}; allowed: "
                "min_std <= init_std_params"
            )
        if self.steps_per_iteration > MAX_STEPS:
            raise ValueError(
                f"num_envs * unroll_length = {self.steps_per_iteration} is out of range; allowed: at most "
                f"{MAX_STEPS} (the int32 step counter)"
            )
        if self.steps_per_iteration % self.num_minibatches:
            raise ValueError(
                f"num_minibatches={self.num_minibatches} does not divide num_envs*unroll_length="
                f"{self.steps_per_iteration}; allowed: a divisor"
            )

    @property
    def steps_per_iteration(self) -> int:
        return self.num_envs * self.unroll_length

    @property
    def num_iterations(self) -> int:
        return max(1, math.ceil(self.total_steps / self.steps_per_iteration))

    @property
    def minibatch_size(self) -> int:
        """Original (un-augmented) samples per minibatch, all devices together."""
        return self.steps_per_iteration // self.num_minibatches

    @property
    def num_updates(self) -> int:
        return self.num_iterations * self.num_epochs * self.num_minibatches


@dataclasses.dataclass(frozen=True)
class RunOptions:
    """How a training run is executed (not what it learns: ``ppo.config.PPOConfig``): the one declaration of every run
    setting, declared like ``PPOConfig``'s (``ppo.config.setting``). ``on_resume``: may change on resume."""

    scenario: str = setting("l1", lambda v: bool(v), "a scenario of envs.registry.SCENARIOS", "the env to train on")
    seed: int = setting(
        0, in_range(0, MAX_SEED), f"an int in [0, {MAX_SEED}]", "PRNG seed (seed i of num_seeds uses seed + i)"
    )
    run_dir: str = setting(
        "",
        anything,
        "a path in a folder you can write",
        "where the run writes (empty: runs/<scenario>_sym<ratio>_seed<seed>_<time>)",
        on_resume=True,
    )
    resume: bool = setting(
        False,
        is_bool,
        "true or false (resume=<run_dir>: resume=true run_dir=<run_dir>)",
        "continue the run in run_dir exactly where it stopped",
        on_resume=True,
    )
    stop_after_steps: int = setting(
        0,
        in_range(0, MAX_STEPS),
        "an int >= 0 (0: run to total_steps)",
        "stop with a checkpoint after this many env steps (one-shot)",
        on_resume=True,
    )
    iters_per_call: int = setting(
        10, in_range(1, None), "an int >= 1", "training iterations per jitted host call", on_resume=True
    )
    eval_every: int = setting(
        50, in_range(0, None), "an int >= 0 (iterations; 0: off)", "deterministic evaluation period", on_resume=True
    )
    eval_envs: int = setting(128, in_range(1, None), "an int >= 1", "episodes of each evaluation", on_resume=True)
    eval_seconds: float = setting(
        0.0,
        in_range(0.0, None),
        "a float >= 0 (0: the training cap, episode_length)",
        "cap of each evaluation episode [s]: a learning curve that the training cap does not flatten (paper: 1000 s)",
        on_resume=True,
    )
    checkpoint_every: int = setting(
        50, in_range(0, None), "an int >= 0 (iterations; 0: only at the end)", "checkpoint period", on_resume=True
    )
    keep_checkpoints: int = setting(3, in_range(1, None), "an int >= 1", "checkpoints kept on disk", on_resume=True)
    progress: bool = setting(True, is_bool, "true or false", "progress bar", on_resume=True)
    matmul_precision: str = setting(
        "highest",
        one_of(MATMUL_PRECISIONS),
        "one of " + ", ".join(MATMUL_PRECISIONS),
        "float32 matmul precision (highest: no TF32, for the MJX solver and the networks)",
    )
    compilation_cache: str = setting(
        DEFAULT_COMPILATION_CACHE,
        anything,
        "a folder (empty: off)",
        "JAX's persistent compilation cache",
        on_resume=True,
    )
    distributed: bool = setting(
        False, is_bool, "true or false", "multi-host: jax.distributed.initialize first", on_resume=True
    )
    coordinator_address: str = setting(
        "", anything, "host:port (empty: from the cluster environment)", "multi-host coordinator", on_resume=True
    )
    num_processes: int = setting(
        -1,
        lambda v: v == -1 or v >= 1,
        "-1 (from the cluster environment) or an int >= 1",
        "multi-host process count",
        on_resume=True,
    )
    process_id: int = setting(
        -1,
        in_range(-1, None),
        "-1 (from the cluster environment) or an int >= 0",
        "this host's process id",
        on_resume=True,
    )

    def __post_init__(self):
        check_fields(self)
