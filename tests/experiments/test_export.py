"""experiments.export's model card: what the policy is, what it was trained on and with which command, its
evaluation and the command that repeats it, how to load and play it (the toy's export, its refusals and the card's
re-run command run as printed are in test_train_cli)."""

import json
import re
import shutil

import pytest

from experiments import export as export_cli
from experiments import train as train_cli
from experiments.common import run_config as cfg_lib


def _evaluation(**changes) -> dict:
    """An experiments.evaluate summary line of the untrained policy (iteration 0, seed 0), as the card reads it."""
    line = {
        "path": "pol",
        "scenario": "l1",
        "seed_index": 0,
        "iteration": 0,
        "env_steps": 0,
        "policy": "deterministic",
        "seed": 1000,
        "max_seconds": 300.0,
        "episodes": 256,
        "episode_length_cap": 15000,
        "mean_episode_length": 330.0,
        "truncated_fraction": 0.0,
        "mean_return": 300.0,
        "mean_episode_duration_s": 6.6,
        "ci95_episode_duration_s": [6.1, 7.1],
        "nni": 0.4,
        "msi_deterministic": 0.0,
        "msi_stochastic": 0.02,
    }
    return {**line, **changes}


def _section(text: str, heading: str) -> str:
    body = text.split(f"## {heading}\n", 1)[1]
    return body.split("\n## ", 1)[0].strip()


@pytest.mark.slow
def test_the_card_of_an_l1_policy_holds_every_item(l1_policy, workdir):
    run = workdir / "run"
    shutil.copytree(l1_policy, run)
    (run / "metrics.csv").write_text("iteration,env_steps,wall_time_s\n0,0,123.4\n")  # the run's own log
    eval_file = workdir / "eval.txt"
    eval_file.write_text("l1: deterministic policy ...\n" + json.dumps(_evaluation()) + "\n")
    assert export_cli.main([f"path={run}", "out=pol", "card=a CPU test, 2026-12-22", f"eval={eval_file}"]) == 0
    text = (workdir / "pol" / "README.md").read_text()

    what = _section(text, "What it is")  # the robot, the kernel it drives, the sizes, the network; the scenario
    for needle in ("COMAN", "gait kernel", "23 joint residuals", "12 kernel parameters", "38 observations -> 35"):
        assert needle in what, (needle, what)
    assert "64x64 tanh" in what and "Scenario `l1`" in what
    assert "flat ground" in what and "U(500, 850) N" in what and "every U(2.5, 3) s" in what and "50 Hz" in what

    training = _section(text, "Training")  # the command that trains it again, the card, the wall-clock
    assert "sym_ratio=0.5" in training
    assert "Trained: a CPU test, 2026-12-22; 123 s of wall-clock to this iteration." in training
    [command] = re.findall(r"^    (python -m experiments\.train .*)$", training, re.M)
    pairs = [tuple(a.split("=", 1)) for a in command.split()[3:]]
    again = cfg_lib.to_json_dict(train_cli.parse(pairs))  # on this CPU: every CPU-scaled key is typed
    saved = json.loads((run / "config.json").read_text())
    skip = {"run_dir", "progress"}
    assert {k: v for k, v in again.items() if k not in skip} == {k: v for k, v in saved.items() if k not in skip}

    evaluation = _section(text, "Evaluation")  # protocol, seed, mean with interval, the cap, NNI, MSI, the command
    for needle in ("256 deterministic episodes of `l1`", "evaluation seed 1000", "capped at 300 s", "**6.60 s**"):
        assert needle in evaluation, (needle, evaluation)
    assert "95 % CI 6.10-7.10" in evaluation and "0 % at the cap" in evaluation and "NNI 0.400" in evaluation
    assert "MSI 0.000 (mean actions) / 0.020 (sampled)" in evaluation
    assert "    python -m experiments.evaluate path=pol scenario=l1 episodes=256 eval_envs=256 max_seconds=300 " in text
    assert evaluation.endswith(" seed=1000")  # deterministic: no stochastic=

    use = _section(text, "Use it")  # in Python, and in the viewer
    assert 'policy.load("pol")' in use and "python -m experiments.play path=pol" in use


def test_an_evaluation_of_the_same_seed_and_iteration_after_other_env_steps_is_another_policy(tmp_path):
    """Another run's policy at the same seed and iteration (another num_envs: other env steps) is refused; a line
    without env steps (older evaluate output) is judged by seed and iteration alone."""
    path = tmp_path / "eval.txt"
    path.write_text(json.dumps(_evaluation(env_steps=4096)) + "\n")
    with pytest.raises(cfg_lib.ConfigError, match=r"evaluates seed 0 at iteration 0, 4096 env steps, not this policy "
                       r"\(seed 0 at iteration 0, 0 env steps\)"):  # fmt: skip
        export_cli._evaluation_of(str(path), 0, 0, 0)
    assert export_cli._evaluation_of(str(path), 0, 0, 4096)["env_steps"] == 4096
    line = _evaluation()
    del line["env_steps"]
    path.write_text(json.dumps(line) + "\n")
    assert export_cli._evaluation_of(str(path), 0, 0, 0)["seed"] == 1000


@pytest.mark.slow
def test_a_card_without_an_evaluation_says_so_and_gives_the_protocol(l1_policy, workdir):
    assert export_cli.main([f"path={l1_policy}", "out=bare"]) == 0
    text = (workdir / "bare" / "README.md").read_text()
    evaluation = _section(text, "Evaluation")
    assert evaluation.startswith("Not evaluated at export")
    assert "episodes=256" in evaluation and "seed=1000" in evaluation
    assert "Trained:" not in text  # no card text and no training log: nothing claimed
