"""experiments.brax_train: Brax PPO's run on the toy env, saved so that experiments.evaluate plays the very policy
Brax's own inference function gives; bad input refused in one line with nothing written."""

from __future__ import annotations

import csv
import json
import re

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from experiments import brax_train, evaluate, export
from experiments.common import brax_runs
from experiments.common import models as model_lib
from experiments.common.run_config import ConfigError


@pytest.fixture(scope="module")
def brax_run(tmp_path_factory):
    run = tmp_path_factory.mktemp("brax") / "toy"
    assert brax_train.main(["scenario=toy", f"run_dir={run}"]) == 0  # the CPU scale: 3 epochs of 128 policy steps
    return run


def test_the_run_saves_its_config_metrics_and_a_policy_per_epoch(brax_run):
    config = json.loads((brax_run / "config.json").read_text())
    assert config["trainer"] == "brax" and config["scenario"] == "toy" and config["num_seeds"] == 1
    assert brax_runs.steps_of(brax_run) == [0, 128, 256, 384]  # the untrained policy, then one per epoch
    rows = list(csv.DictReader((brax_run / "metrics.csv").open()))
    assert [int(r["env_steps"]) for r in rows] == [128, 256, 384]
    assert all(float(r["training/sps"]) > 0 for r in rows)
    summary = json.loads((brax_run / "summary.json").read_text())
    assert summary["env_steps"] == 384 and summary["steps_per_s"] == pytest.approx(float(rows[2]["training/sps"]), 1e-3)
    assert 0 <= summary["compile_s"] <= float(rows[1]["wall_time_s"]) + 0.05  # (rounded to 0.1 s)


def test_the_loaded_policy_acts_as_braxs_own_inference_function(brax_run):
    from brax.io import model as brax_model
    from brax.training.agents.ppo import networks as ppo_networks

    model = model_lib.load(str(brax_run))
    assert model.meta["env_steps"] == 384 and model.label == brax_run.name
    env = model.env()
    act = model.act(env)
    config = json.loads((brax_run / "config.json").read_text())
    networks = brax_runs.make_networks(config["obs_size"], config["action_size"], config)
    params = brax_model.load_params(str(brax_run / "checkpoints" / "384" / brax_runs.PARAMS_FILE))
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
    assert [s["env_steps"] for s in summaries] == [128, 384]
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


def test_a_path_or_seed_the_run_does_not_have_is_refused_in_one_line(brax_run, toy_policy):
    for path, needle in (
        (f"{brax_run}@1", f"path='{brax_run}@1': seed 1 is out of range"),
        (str(brax_run / "policy"), "is no saved policy of the Brax run"),  # not one of its paths
        (str(brax_run / "checkpoints" / "999"), "steps: 0, 128, 256, 384"),
    ):
        with pytest.raises(ConfigError, match=re.escape(needle)):
            model_lib.load(path)
    with pytest.raises(ConfigError, match="seed_index=1 is out of range"):
        model_lib.load(str(brax_run), seed_index=1)
    with pytest.raises(ConfigError, match="differs from"):  # not one program with one of ours
        evaluate.run(path=f"{brax_run},{toy_policy}", episodes=2, eval_envs=2, max_seconds=0.1, progress=False)


def test_brax_trains_under_our_wrappers_and_a_failed_start_leaves_no_folder(tmp_path, monkeypatch, capsys):
    """Brax gets this project's auto-reset (which resets the env's whole info, the gait kernel's state too), no
    epoch-start resets; a run that fails before its first checkpoint leaves nothing behind."""
    from brax.training.agents.ppo import train as brax_ppo

    from envs import registry, wrappers

    seen = {}

    def fake_train(**kwargs):
        seen.update(kwargs)
        env = kwargs["wrap_env_fn"](registry.make_env("toy"), episode_length=5, action_repeat=1, randomization_fn=None)
        seen["wrapped"] = env
        raise RuntimeError("stop here")

    monkeypatch.setattr(brax_ppo, "train", fake_train)
    run = tmp_path / "failed"
    with pytest.raises(RuntimeError, match="stop here"):
        brax_train.main(["scenario=toy", f"run_dir={run}"])
    assert isinstance(seen["wrapped"], wrappers.AutoResetWrapper) and seen["num_resets_per_eval"] == 0
    assert not run.exists()
    capsys.readouterr()


def test_a_brax_policy_of_the_robot_acts_on_its_observations_with_the_msi(tmp_path):
    """A Brax run of L1 (untrained params of Brax's own network, saved as the command saves them): loaded, it acts
    on L1's 38 observations within [-1, 1] and gives the MSI from the env's mirror maps (no physics compiled)."""
    from brax.training.acme import running_statistics

    from envs import registry

    env = registry.make_env("l1")
    config = {"trainer": "brax", "scenario": "l1", "env": brax_train.env_options(env), "num_seeds": 1}
    config.update(obs_size=int(env.observation_size), action_size=int(env.action_size))
    config.update(policy_hidden_layer_sizes=[16], value_hidden_layer_sizes=[16])
    run = tmp_path / "brax_l1"
    run.mkdir()
    (run / "config.json").write_text(json.dumps(config))
    networks = brax_runs.make_networks(config["obs_size"], config["action_size"], config)
    normalizer = running_statistics.init_state(jax.ShapeDtypeStruct((config["obs_size"],), jnp.float32))
    policy = networks.policy_network.init(jax.random.PRNGKey(0))
    brax_runs.save(run / "checkpoints" / "0", (normalizer, policy, None))
    model = model_lib.load(str(run))
    assert model.scenario == "l1" and model.env_options("l1") == {"action_repeat": 4}
    act = model.act(model.env())
    obs = jax.random.normal(jax.random.PRNGKey(1), (3, 38))
    action, extra = act(model.act_args, obs, jax.random.PRNGKey(2))
    assert action.shape == (3, 35) and bool(jnp.all(jnp.abs(action) <= 1.0))
    assert extra["msi_deterministic"].shape == (3,) and bool(jnp.all(extra["msi_deterministic"] >= 0))


def test_braxs_own_evaluation_adds_its_columns_not_a_row(tmp_path):
    run = tmp_path / "evals"
    assert brax_train.main(["scenario=toy", f"run_dir={run}", "brax_evals=true", "num_evals=3"]) == 0
    rows = list(csv.DictReader((run / "metrics.csv").open()))
    assert [int(r["env_steps"]) for r in rows] == [128, 256]  # its evaluation at step 0 gives no row
    assert all(float(r["eval/episode_reward"]) == float(r["eval/episode_reward"]) for r in rows)  # finite, present
