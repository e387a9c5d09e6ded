"""experiments.brax_train: Brax PPO's run on the toy env, saved so that experiments.evaluate plays the very policy
Brax's own inference function gives; bad input refused in one line with nothing written."""

from __future__ import annotations

import csv
import json

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from experiments import brax_train, evaluate, export
from experiments.common import brax_runs
from experiments.common import models as model_lib


@pytest.fixture(scope="module")
def brax_run(tmp_path_factory):
    run = tmp_path_factory.mktemp("brax") / "toy"
    assert brax_train.main(["scenario=toy", f"run_dir={run}"]) == 0  # the CPU scale: 2 epochs of 128 policy steps
    return run


def test_the_run_saves_its_config_metrics_and_a_policy_per_epoch(brax_run):
    config = json.loads((brax_run / "config.json").read_text())
    assert config["trainer"] == "brax" and config["scenario"] == "toy" and config["num_seeds"] == 1
    assert brax_runs.steps_of(brax_run) == [0, 128, 256]  # the untrained policy, then one per epoch
    rows = list(csv.DictReader((brax_run / "metrics.csv").open()))
    assert [int(r["env_steps"]) for r in rows] == [128, 256]
    assert all(float(r["training/sps"]) > 0 for r in rows)
    summary = json.loads((brax_run / "summary.json").read_text())
    assert summary["env_steps"] == 256 and summary["steps_per_s"] > 0 and summary["compile_s"] >= 0


def test_the_loaded_policy_acts_as_braxs_own_inference_function(brax_run):
    from brax.io import model as brax_model
    from brax.training.agents.ppo import networks as ppo_networks

    model = model_lib.load(str(brax_run))
    assert model.meta["env_steps"] == 256 and model.label == brax_run.name
    env = model.env()
    act = model.act(env)
    config = json.loads((brax_run / "config.json").read_text())
    networks = brax_runs.make_networks(config["obs_size"], config["action_size"], config)
    params = brax_model.load_params(str(brax_run / "checkpoints" / "256" / brax_runs.PARAMS_FILE))
    brax_policy = ppo_networks.make_inference_fn(networks)(params, deterministic=True)
    obs = jax.random.normal(jax.random.PRNGKey(1), (5, config["obs_size"]))
    ours, extra = act(model.act_args, obs, jax.random.PRNGKey(2))
    theirs, _ = brax_policy(obs, jax.random.PRNGKey(2))
    np.testing.assert_allclose(np.asarray(ours), np.clip(np.asarray(theirs), -1, 1), rtol=1e-6, atol=1e-6)
    assert {"msi_deterministic", "msi_stochastic"} <= set(extra)  # the toy env has mirror maps
    sampled, _ = model.act(env, stochastic=True)(model.act_args, obs, jax.random.PRNGKey(2))
    assert not jnp.allclose(sampled, ours)  # a sample, not the mode

    untrained = model_lib.load(str(brax_run / "checkpoints" / "0"))
    assert untrained.meta["env_steps"] == 0
    assert not np.allclose(np.asarray(act(untrained.act_args, obs, jax.random.PRNGKey(2))[0]), np.asarray(ours))


def test_experiments_evaluate_plays_the_run_and_stacks_its_steps(brax_run):
    both = f"{brax_run / 'checkpoints' / '128'},{brax_run}"
    summaries = evaluate.run(path=both, episodes=4, eval_envs=4, max_seconds=1.0, progress=False)
    assert [s["env_steps"] for s in summaries] == [128, 256]
    for s in summaries:
        assert s["episodes"] == 4 and np.isfinite(s["mean_episode_duration_s"]) and s["mean_episode_duration_s"] > 0


def test_bad_input_is_refused_in_one_line_with_nothing_written(tmp_path, brax_run, capsys):
    run = tmp_path / "new"
    assert brax_train.main(["scenario=toy", f"run_dir={run}", "num_envs=8", "batch_size=3", "num_minibatches=2"]) == 2
    assert "is not a multiple of num_envs=8" in capsys.readouterr().err and not run.exists()
    assert brax_train.main(["scenario=toy", f"run_dir={brax_run}"]) == 2
    assert "is not empty" in capsys.readouterr().err
    assert export.main([f"path={brax_run}", f"out={tmp_path / 'exported'}"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "is a Brax run" in err[0] and not (tmp_path / "exported").exists()
