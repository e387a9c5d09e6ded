"""Runs of Brax PPO (``experiments.brax_train``): their layout, and their policy as a ``ppo.evaluation.Act``.

A run is ``run_dir/config.json`` (``"trainer": "brax"``, the scenario, its env options, the Brax settings and the
network's keyword arguments) and ``run_dir/checkpoints/<steps>/brax_params.pkl``: Brax's own pickle
(``brax.io.model``) of (observation normaliser, policy params), the first two of the three params ``ppo.train``
returns, which is what Brax's ``make_inference_fn`` reads (a pickle: load only runs you trust).
``experiments.common.models.load`` reads such a run like one of ours, so that ``experiments.evaluate``, ``play`` and
``render`` play it on the same protocol.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import jax

from experiments.common.run_config import ConfigError
from ppo import evaluation

TRAINER = "brax"
PARAMS_FILE = "brax_params.pkl"
CHECKPOINTS = "checkpoints"
NETWORK_KEYS = ("policy_hidden_layer_sizes", "value_hidden_layer_sizes")  # the network factory's keyword arguments


def run_dir_of(path: str | Path) -> Path | None:
    """The Brax run that ``path`` (the run, its checkpoints folder or one step of it) belongs to, or None."""
    p = Path(path).absolute()
    for q in (p, *p.parents[:2]):
        cfg = q / "config.json"
        if cfg.is_file():
            try:
                return q if json.loads(cfg.read_text()).get("trainer") == TRAINER else None
            except (OSError, ValueError):
                return None
    return None


def make_networks(obs_size: int, action_size: int, config: dict):
    """Brax's PPO networks of the run: observation normalisation on, the factory's saved keyword arguments."""
    from brax.training.acme import running_statistics
    from brax.training.agents.ppo import networks as ppo_networks

    return ppo_networks.make_ppo_networks(
        obs_size,
        action_size,
        # what Brax's ppo.train passes its factory (brax/training/agents/ppo/train.py); its stub types it narrower
        preprocess_observations_fn=running_statistics.normalize,  # pyright: ignore[reportArgumentType]
        policy_hidden_layer_sizes=tuple(config["policy_hidden_layer_sizes"]),
        value_hidden_layer_sizes=tuple(config["value_hidden_layer_sizes"]),
    )


def save(step_dir: Path, params: Any) -> None:
    """(normaliser, policy) of Brax's params, written whole or not at all."""
    from brax.io import model as brax_model

    step_dir.mkdir(parents=True, exist_ok=True)
    tmp = step_dir / (PARAMS_FILE + ".tmp")
    brax_model.save_params(str(tmp), (params[0], params[1]))
    tmp.replace(step_dir / PARAMS_FILE)


def steps_of(run: Path) -> list[int]:
    """The run's saved steps, oldest first."""
    folder = run / CHECKPOINTS
    if not folder.is_dir():
        return []
    return sorted(int(d.name) for d in folder.iterdir() if d.name.isdigit() and (d / PARAMS_FILE).is_file())


def load(path: str, run: Path) -> tuple[Any, dict, dict]:
    """(act_args = (normaliser, policy params), meta, config) of ``path``: the run or its checkpoints folder (the last
    step), or one step of it; any other path under the run is refused in one line."""
    from brax.io import model as brax_model

    config = json.loads((run / "config.json").read_text())
    p, saved = Path(path).absolute(), steps_of(run)
    steps = ", ".join(map(str, saved)) or "none saved"
    allowed = f"allowed: the run, its {CHECKPOINTS} folder or {CHECKPOINTS}/<step> (steps: {steps})"
    if p in (run, run / CHECKPOINTS):
        if not saved:
            raise ConfigError(f"path={path!r} is a Brax run without a saved policy; {allowed}")
        step = saved[-1]
    elif p.parent == run / CHECKPOINTS and p.name.isdigit() and int(p.name) in saved:
        step = int(p.name)
    else:
        raise ConfigError(f"path={path!r} is no saved policy of the Brax run {str(run)!r}; {allowed}")
    params = brax_model.load_params(str(run / CHECKPOINTS / str(step) / PARAMS_FILE))
    meta = {
        "iteration": None,  # Brax counts env steps, not our iterations
        "env_steps": step,
        "obs_size": config["obs_size"],
        "action_size": config["action_size"],
        "network": {"kind": TRAINER, **{k: config[k] for k in NETWORK_KEYS}},
        "config": config,
    }
    return jax.tree.map(jax.numpy.asarray, tuple(params)), meta, config


def act(env, config: dict, stochastic: bool = False) -> evaluation.Act:
    """The run's policy on ``env``: Brax's tanh-squashed Gaussian, its mode (``stochastic``: a sample), with the MSI
    of ``ppo.evaluation.distribution_act``."""
    networks = make_networks(int(env.observation_size), int(env.action_size), config)
    law = networks.parametric_action_distribution

    def dist(act_args, obs, key):
        normalizer, policy = act_args
        logits = networks.policy_network.apply(normalizer, policy, obs)
        return law.mode(logits), law.postprocess(law.sample_no_postprocessing(logits, key))

    return evaluation.distribution_act(env, dist, stochastic)
