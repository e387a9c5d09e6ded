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


def as_format_v0(folder):
    """Rewrites a policy folder of ``write_untrained_policy`` in place as a run saved before any of format version 1
    existed (``ppo.checkpoint_format.upgrade_v0_to_v1``) would have it: no ``format_version`` in its meta or
    config.json, no network spec, no ``env_clock`` flag; a config without ``env.action_repeat`` (read as 200 Hz),
    ``eval_seconds`` and ``preset``. Returns the folder."""
    import json
    from pathlib import Path

    folder = Path(folder)

    def old_config(config):
        config = {k: v for k, v in config.items() if k not in ("format_version", "eval_seconds", "preset")}
        return {**config, "env": {k: v for k, v in config["env"].items() if k != "action_repeat"}}

    for path in (folder / "checkpoints").glob("*/meta/metadata"):  # orbax's JSON item: the meta as saved
        meta = json.loads(path.read_text())
        meta = {k: v for k, v in meta.items() if k not in ("format_version", "network", "env_clock")}
        path.write_text(json.dumps({**meta, "config": old_config(meta["config"])}))
    config = json.loads((folder / "config.json").read_text())
    (folder / "config.json").write_text(json.dumps(old_config(config), indent=2) + "\n")
    return folder


@pytest.fixture(scope="session")
def l1_policy(tmp_path_factory):
    """An untrained L1 policy folder (``write_untrained_policy``), shared by the tests that play or export one."""
    return write_untrained_policy(tmp_path_factory.mktemp("l1_policy") / "l1_untrained")


@pytest.fixture(scope="session")
def l1_policy_v0(l1_policy, tmp_path_factory):
    """``l1_policy`` as a run saved before format version 1 (``as_format_v0``): the same weights and normaliser."""
    import shutil

    folder = tmp_path_factory.mktemp("l1_policy_v0") / "l1_untrained_v0"
    shutil.copytree(l1_policy, folder)
    return as_format_v0(folder)


@pytest.fixture
def untrained_policy():
    """``write_untrained_policy`` itself, for a test that needs a policy of another seed or scenario (test modules
    cannot import this conftest)."""
    return write_untrained_policy


@pytest.fixture
def toy_policy(tmp_path):
    """An untrained toy policy folder (``write_untrained_policy``): built in about a second, for the fast tier."""
    return write_untrained_policy(tmp_path / "toy_untrained", scenario="toy")


@pytest.fixture
def toy_policy_v0(toy_policy, tmp_path):
    """``toy_policy`` as a run saved before format version 1 (``as_format_v0``), in a folder of its own."""
    import shutil

    return as_format_v0(shutil.copytree(toy_policy, tmp_path / "toy_untrained_v0"))
