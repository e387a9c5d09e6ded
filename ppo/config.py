"""``PPOConfig`` and ``RunOptions``: the one declaration of every training and run setting (default, range, meaning).

Each field is a ``ppo.settings.setting(default, rule, doc)``: the rule is the predicate the dataclass checks on
construction and writes what it allows; it and ``doc`` are the words the command line shows
(``experiments.common.run_config`` builds its keys, ``--help`` and validation from these fields; its only edit is the
CPU scale, a ``dataclasses.replace``). ``on_resume=True``
marks a setting that may change when a run is resumed (everything else must match the saved run, so resume is exact).

The defaults are the full scale for one accelerator, for the env's default 50 Hz policy (``env.action_repeat=4``,
``envs.base.default_config``, the one place the rate is decided): 1024 envs x 8 policy steps = 8,192 samples per
iteration (the paper's batch), 8 minibatches of 1,024, 4 epochs, 12.5M policy steps (the paper's 50M control steps,
Kasaei et al. Sec. IV; 1,526 iterations), episodes of 20 s. The learning settings are preset ``b`` of
``ppo.presets`` (docs/learning.md says why): initial std 0.15 with a floor of 0.05 and no entropy bonus, the
adaptive-KL learning rate of rsl_rl (``rsl_rl/algorithms/ppo.py``) from 1e-3 with a KL target of 0.03, PopArt value
normalisation, gamma 0.99 and lambda 0.95 per policy step (a 2 s discount horizon at 50 Hz, as 0.9975 is at the
paper's 200 Hz), symmetric augmentation at the paper's ratio 1/2 without the mirror loss. At these defaults an
asymmetric policy's mirrored samples carry almost no policy gradient (their copied old log-probs put their ratios
outside the clip range): they train the critic and the normaliser (docs/learning.md, "Symmetric augmentation").
"""

from __future__ import annotations

import dataclasses
import math

from ppo import networks as nets
from ppo import symmetry as sym_lib
from ppo.presets import PRESETS
from ppo.settings import (
    NON_NEGATIVE,
    POSITIVE,
    POSITIVE_INT,
    boolean,
    check_fields,
    choice,
    floats,
    int_list,
    ints,
    setting,
    text,
)

MAX_STEPS = 2**31 - 1  # the env step counter is int32
LR_SCHEDULES = ("linear", "adaptive")
# rsl_rl's adaptive-KL rule (rsl_rl/algorithms/ppo.py): lr / 1.5 when KL > 2 desired_kl, x 1.5 when KL < desired_kl / 2
ADAPTIVE_LR_FACTOR = 1.5
ADAPTIVE_LR_BOUNDS = (1e-5, 1e-2)
MAX_SEED = 2**31 - 1
MATMUL_PRECISIONS = ("default", "high", "highest")
DEFAULT_COMPILATION_CACHE = "~/.cache/hybrid-locomotion/jax"


@dataclasses.dataclass(frozen=True)
class PPOConfig:
    """PPO hyper-parameters (static). Sizes are global (all devices together)."""

    # --- scale ---
    num_envs: int = setting(1024, POSITIVE_INT, "parallel envs per seed")
    unroll_length: int = setting(8, POSITIVE_INT, "env steps (policy steps) per env per iteration")
    num_minibatches: int = setting(8, POSITIVE_INT, "minibatches per epoch (divides num_envs*unroll_length)")
    num_epochs: int = setting(4, POSITIVE_INT, "passes over each iteration's samples")
    total_steps: int = setting(
        12_500_000,
        ints(1, MAX_STEPS),
        "env steps (policy steps) per seed (the linear schedule's length); 12.5M at 50 Hz = the paper's 50M at 200 Hz",
        on_resume=True,
    )
    episode_length: int = setting(4000, POSITIVE_INT, "control steps (200 Hz) before truncation")
    reset_refresh: int = setting(
        16,
        ints(0, special={0: "reset on demand"}),
        "redraw the auto-reset pool every this many steps (envs.wrappers)",
    )
    random_initial_age: bool = setting(
        False,
        boolean(),
        "a fresh run's first episodes start at ages drawn uniformly from [0, the cap) (legged_gym's "
        "init_at_random_ep_len), so that the time limit does not end the whole population's episodes at once (the "
        "first cap's logged episode durations are cut short by it)",
    )
    num_seeds: int = setting(1, ints(1, 1024), "independent seeds trained together, vmapped in one program")
    # --- optimiser ---
    learning_rate: float = setting(
        1e-3,
        POSITIVE,
        "the initial lr (adaptive) or the start of the linear decay",
    )
    final_learning_rate: float = setting(0.0, NON_NEGATIVE, "end of the linear decay (lr_schedule=linear)")
    value_learning_rate: float = setting(
        0.0,
        floats(0.0, special={0.0: "the policy's"}),
        "the critic's own constant Adam rate (0: the critic shares the policy's rate and schedule)",
    )
    lr_schedule: str = setting(
        "adaptive",
        choice(LR_SCHEDULES),
        "adaptive: KL-driven (rsl_rl); linear: learning_rate -> final_learning_rate",
    )
    desired_kl: float = setting(0.03, POSITIVE, "target approx KL per minibatch of lr_schedule=adaptive")
    adam_eps: float = setting(1e-5, POSITIVE, "Adam's epsilon")
    max_grad_norm: float = setting(1.0, POSITIVE, "gradient-norm clip")
    separate_grad_clip: bool = setting(
        True, boolean(), "clip actor and critic gradients each to max_grad_norm (else one global norm)"
    )
    # --- PPO objective ---
    discount: float = setting(
        0.99,
        floats(0.0, 1.0, lo_open=True),
        "gamma per policy step; 0.99 is a 2 s horizon at the env's default 50 Hz policy (0.5 s at 200 Hz)",
    )
    gae_lambda: float = setting(0.95, floats(0.0, 1.0), "GAE lambda")
    clip_eps: float = setting(0.2, POSITIVE, "PPO ratio clip")
    dual_clip: float = setting(
        3.0,
        floats(1.0, lo_open=True, special={0.0: "off"}),
        "bound on the objective of negative-advantage samples (ppo.losses)",
    )
    vf_coef: float = setting(0.5, NON_NEGATIVE, "value-loss coefficient")
    ent_coef: float = setting(0.0, NON_NEGATIVE, "entropy-bonus coefficient")
    reward_scaling: float = setting(1.0, POSITIVE, "rewards are multiplied by this")
    normalize_value: bool = setting(True, boolean(), "PopArt value-target normalisation (ppo.value_norm)")
    normalize_advantage: bool = setting(True, boolean(), "advantages normalised over the whole batch")
    # --- symmetry (paper Sec. III-B; ppo.symmetry) ---
    sym_ratio: float = setting(
        0.5, sym_lib.SYM_RATIO, "mirrored samples per original sample of a minibatch (paper: 1/2)"
    )
    mirror_logprob: str = setting(
        "copy",
        choice(sym_lib.MIRROR_LOGPROB),
        "old log-prob of a mirrored sample: the original's (copy) or recomputed",
    )
    mirror_weight_clip: float = setting(
        0.0, floats(0.0, special={0.0: "off"}), "truncated importance weight of mirrored samples"
    )
    mirror_loss_coef: float = setting(
        0.0,
        floats(0.0, special={0.0: "off"}),
        "mirror loss on the mirrored samples (ppo.losses.mirror_loss)",
    )
    tie_log_std: bool = setting(True, boolean(), "log-std = the mirror average of a free vector (needs mirror maps)")
    sym_normalization: bool = setting(True, boolean(), "observation statistics shared by mirrored observations")
    # --- observations ---
    normalize_observations: bool = setting(True, boolean(), "running mean/std observation normalisation")
    obs_clip: float = setting(5.0, floats(0.0, special={0.0: "no clipping"}), "clip of the normalised observations")
    # --- networks ---
    hidden_sizes: tuple[int, ...] = setting((64, 64), int_list(1), "policy MLP layers")
    value_hidden_sizes: tuple[int, ...] = setting((64, 64), int_list(1), "critic MLP layers")
    activation: str = setting("tanh", choice(tuple(nets.ACTIVATIONS)), "hidden-layer activation")
    init_std: float = setting(
        0.15,
        POSITIVE,
        "initial policy std of every action (the joint residuals)",
    )
    init_std_params: float = setting(
        0.0,
        floats(0.0, special={0.0: "init_std"}),
        "initial std of the kernel-parameter actions (env.action_groups['params'])",
    )
    min_std: float = setting(
        0.05,
        POSITIVE,
        "floor on the policy std (exploration never dies out)",
    )

    def __post_init__(self):
        check_fields(self)
        for name in ("hidden_sizes", "value_hidden_sizes"):  # hashable: the config is a static jit argument
            object.__setattr__(self, name, tuple(getattr(self, name)))
        # the floor below every initial std: the networks' own rule (ppo.networks.check_std_floor)
        nets.check_std_floor((self.init_std, self.init_std_params or self.init_std), self.min_std)
        lo, hi = ADAPTIVE_LR_BOUNDS
        if self.lr_schedule == "adaptive" and not lo <= self.learning_rate <= hi:
            raise ValueError(
                f"learning_rate={self.learning_rate!r} is outside the adaptive schedule's bounds; "
                f"allowed with lr_schedule=adaptive: [{lo:g}, {hi:g}]"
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

    scenario: str = setting("l1", text("a scenario of envs.registry.SCENARIOS", ok=bool, bad=""), "the env to train on")
    preset: str = setting(
        "",
        choice(PRESETS, empty="none"),
        "a named learning arm (ppo.presets; its settings first, key=value beside it wins), recorded in config.json",
    )
    seed: int = setting(0, ints(0, MAX_SEED), "PRNG seed (seed i of num_seeds uses seed + i)")
    run_dir: str = setting(
        "",
        text("a path in a folder you can write"),
        "where the run writes (empty: runs/<scenario>_sym<ratio>_seed<seed>_<time>)",
        on_resume=True,
    )
    resume: bool = setting(
        False,
        boolean(also="or a run directory (resume=<run_dir>: resume=true run_dir=<run_dir>)"),
        "continue the run in run_dir exactly where it stopped",
        on_resume=True,
    )
    stop_after_steps: int = setting(
        0,
        ints(0, MAX_STEPS, special={0: "run to total_steps"}),
        "stop with a checkpoint once the run has this many env steps (from its start, a resume's too; one-shot)",
        on_resume=True,
    )
    iters_per_call: int = setting(10, POSITIVE_INT, "training iterations per jitted host call", on_resume=True)
    eval_every: int = setting(
        50, ints(0, special={0: "off"}), "deterministic evaluation period [iterations]", on_resume=True
    )
    eval_envs: int = setting(128, POSITIVE_INT, "episodes of each in-training evaluation", on_resume=True)
    eval_seconds: float = setting(
        0.0,
        floats(0.0, special={0.0: "the training cap, episode_length"}),
        "cap of each evaluation episode [s]: a learning curve that the training cap does not flatten (paper: 1000 s)",
        on_resume=True,
    )
    checkpoint_every: int = setting(
        50, ints(0, special={0: "only at the end"}), "checkpoint period [iterations]", on_resume=True
    )
    keep_checkpoints: int = setting(3, POSITIVE_INT, "checkpoints kept on disk", on_resume=True)
    progress: bool = setting(True, boolean(), "progress bar", on_resume=True)
    matmul_precision: str = setting(
        "highest",
        choice(MATMUL_PRECISIONS),
        "float32 matmul precision (highest: no TF32, for the MJX solver and the networks)",
    )
    compilation_cache: str = setting(
        DEFAULT_COMPILATION_CACHE,
        text("a folder (empty: off)"),
        "JAX's persistent compilation cache",
        on_resume=True,
    )
    distributed: bool = setting(False, boolean(), "multi-host: jax.distributed.initialize first", on_resume=True)
    coordinator_address: str = setting(
        "", text("host:port (empty: from the cluster environment)"), "multi-host coordinator", on_resume=True
    )
    num_processes: int = setting(
        -1,
        ints(1, special={-1: "from the cluster environment"}),
        "multi-host process count",
        on_resume=True,
    )
    process_id: int = setting(
        -1,
        ints(0, special={-1: "from the cluster environment"}),
        "this host's process id",
        on_resume=True,
    )

    def __post_init__(self):
        check_fields(self)
