"""Named learning arms: ``preset=<name>`` of ``experiments.train`` (docs/ablations.md cites these names).

A preset sets every key that any arm varies (``ARM_KEYS``), so that what a name means does not move when a default
does; ``key=value`` arguments given beside it win over it, and ``config.json`` records its name (``preset``). The
arms are those of the 1024-env study (docs/ablations.md, "The 1024-env recipe"): U0 is the learning defaults of
2026-12-20, B the recipe that first reached the paper's L1 magnitude (the defaults since 2026-12-21).
"""

from __future__ import annotations

from typing import Any

ARM_KEYS: tuple[str, ...] = (
    "num_envs",
    "desired_kl",
    "mirror_loss_coef",
    "sym_ratio",
    "mirror_logprob",
    "mirror_weight_clip",
    "tie_log_std",
)


def _arm(num_envs: int, desired_kl: float, mirror_loss_coef: float, **rest: Any) -> dict[str, Any]:
    arm = {
        "num_envs": num_envs,
        "desired_kl": desired_kl,
        "mirror_loss_coef": mirror_loss_coef,
        "sym_ratio": 0.5,
        "mirror_logprob": "copy",
        "mirror_weight_clip": 0.0,
        "tie_log_std": True,
        **rest,
    }
    assert tuple(arm) == ARM_KEYS, arm  # every preset says every arm key, in one order
    return arm


# name -> (what it is, its settings)
PRESETS: dict[str, tuple[str, dict[str, Any]]] = {
    "u0": ("the defaults of 2026-12-20: 4096 envs, KL 0.01, mirror loss 1", _arm(4096, 0.01, 1.0)),
    "u1": ("U0 at 1024 envs per seed (4x the updates per sample)", _arm(1024, 0.01, 1.0)),
    "u1_kl03": ("U1 with the KL target 0.03 (arm K)", _arm(1024, 0.03, 1.0)),
    "u1_nomirror": ("U1 without the mirror loss", _arm(1024, 0.01, 0.0)),
    "b": ("U1, KL 0.03, no mirror loss (arm B; the defaults)", _arm(1024, 0.03, 0.0)),
    "b_envs512": ("B at 512 envs per seed (2x B's updates)", _arm(512, 0.03, 0.0)),
    "b_asym": ("B without augmentation, the paper's Asym (arm S0)", _arm(1024, 0.03, 0.0, sym_ratio=0.0)),
    "b_recompute": (
        "B with recomputed mirrored log-probs and their truncated weight",
        _arm(1024, 0.03, 0.0, mirror_logprob="recompute", mirror_weight_clip=1.0),
    ),
    "b_mirror01": ("B with the mirror loss at 0.1", _arm(1024, 0.03, 0.1)),
    "b_mirror003": (
        "B with the mirror loss at 0.03 (between b_mirror01's half-symmetric policy and b's asymmetric one)",
        _arm(1024, 0.03, 0.03),
    ),
    "b_literal": (
        "B with the paper read literally: recomputed mirrored log-probs, untruncated (the dual clip bounds them), a "
        "free std",
        _arm(1024, 0.03, 0.0, mirror_logprob="recompute", tie_log_std=False),
    ),
}


def preset_pairs(name: str) -> list[tuple[str, str]]:
    """The preset's settings as the command line's ``(key, value)`` pairs (parsed and checked like typed ones)."""
    return [(key, str(value)) for key, value in PRESETS[name][1].items()]


def describe() -> list[tuple[str, str]]:
    """(name, what it is and its settings) of every preset (``--help`` and docs/settings.md)."""
    return [
        (name, f"{doc} ({' '.join(f'{k}={v:g}' if isinstance(v, float) else f'{k}={v}' for k, v in arm.items())})")
        for name, (doc, arm) in PRESETS.items()
    ]
