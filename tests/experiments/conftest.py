"""``workdir``: the working directory moved to a fresh tmp dir, so that a CLI's default outputs (``runs/...``,
``results/...``) land there; the CLI tests train the ``toy`` scenario (``envs.toy``) in seconds."""

import pytest


@pytest.fixture
def workdir(monkeypatch, tmp_path):
    monkeypatch.chdir(tmp_path)
    return tmp_path


def write_untrained_policy(folder, scenario: str = "l1", seed: int = 0):
    """A policy folder as ``experiments.export`` writes it (``config.json``, a policy-only checkpoint at iteration 0
    with its network spec) of a freshly initialised policy of ``scenario`` under the accelerator's defaults: what a
    test of a command that loads a robot policy needs, built in seconds without training or compiling the env. Its
    mean action is near 0 (the kernel's own parameters, small residuals)."""
    import json
    from pathlib import Path

    import jax

    from envs import registry
    from experiments.common import run_config as cfg_lib
    from ppo import checkpoint as ckpt_lib
    from ppo import normalization
    from ppo import policy as policy_lib
    from ppo import trainer as trainer_lib

    config = cfg_lib.default_config("gpu")
    config.scenario, config.seed = scenario, seed
    config = cfg_lib.with_policy_rate(config)
    env = registry.make_env(scenario, **cfg_lib.env_overrides(config))
    trainer = trainer_lib.make_train(env, cfg_lib.ppo_config(config))
    params = trainer.networks.init(jax.random.PRNGKey(seed), trainer.obs_size)
    saved = cfg_lib.to_json_dict(config)
    meta = {
        "config": saved,
        "obs_size": trainer.obs_size,
        "action_size": trainer.action_size,
        "network": policy_lib.network_spec(trainer),
        "iteration": 0,
        "env_steps": 0,
    }
    folder = Path(folder)
    ckpt_lib.save_policy(folder / "checkpoints", 0, params.policy, normalization.init(trainer.obs_size), meta)
    (folder / "config.json").write_text(json.dumps(saved, indent=2) + "\n")
    return folder


@pytest.fixture(scope="session")
def l1_policy(tmp_path_factory):
    """An untrained L1 policy folder (``write_untrained_policy``), shared by the tests that play or export one."""
    return write_untrained_policy(tmp_path_factory.mktemp("l1_policy") / "l1_untrained")
