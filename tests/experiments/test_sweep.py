"""experiments.sweep on the toy scenario: every ratio x seeds trained, best seed and curves computed from the logs,
a second call resumes (trains nothing) and gives the same result; bad input exits 2 before any training."""

import json

import numpy as np
import pytest

from experiments import sweep
from experiments.common import cli

TRAIN = (
    "num_envs=8 unroll_length=8 num_minibatches=2 num_epochs=1 episode_length=10 total_steps=256 iters_per_call=2 "
    "checkpoint_every=0 seed=1"
)


@pytest.mark.slow
def test_sweep_trains_every_configuration_and_picks_the_best_seed(workdir, capsys):
    root = workdir
    argv = ["out=sw", "scenarios=toy", "ratios=0,0.5", "seeds=2", f"train_args={TRAIN}", "progress=false"]
    assert sweep.main(argv) == 0
    best = json.loads((root / "sw" / "best.json").read_text())
    assert set(best) == {"toy_sym0", "toy_sym0.5"}
    rows = cli.read_csv(root / "sw" / "curves.csv")
    for name, ratio in (("toy_sym0", 0.0), ("toy_sym0.5", 0.5)):
        assert json.loads((root / "sw" / name / "config.json").read_text())["sym_ratio"] == ratio
        per_seed = [cli.read_csv(root / "sw" / name / f"seed_{i}" / "metrics.csv") for i in (0, 1)]
        dur = np.array([[float(r["episode_duration_s"]) for r in rows_i] for rows_i in per_seed])  # [seed, row]
        assert dur.shape == (2, 2)  # 4 iterations logged every 2
        last = dur[:, -1]  # the last tenth of 2 rows is the last row
        assert best[name]["seed"] == int(np.argmax(last)) and best[name]["score"] == pytest.approx(last.max())
        assert best[name]["path"].endswith(f"{name}@{best[name]['seed']}")
        mine = [r for r in rows if r["scenario"] == "toy" and float(r["ratio"]) == ratio]
        np.testing.assert_allclose([float(r["mean_duration_s"]) for r in mine], dur.mean(axis=0), rtol=1e-6)
        np.testing.assert_allclose([float(r["max_duration_s"]) for r in mine], dur.max(axis=0), rtol=1e-6)
        steps = [float(r["env_steps"]) for r in per_seed[0]]  # the toy has no action repeat: one control step each
        assert [float(r["env_steps"]) for r in mine] == [float(r["control_steps"]) for r in mine] == steps
    assert (root / "sw" / "learning_curves.png").stat().st_size > 10_000
    # a second call resumes the finished runs: no new rows, the same choice
    assert sweep.main(argv) == 0
    assert json.loads((root / "sw" / "best.json").read_text()) == best
    assert len(cli.read_csv(root / "sw" / "toy_sym0" / "seed_0" / "metrics.csv")) == 2


@pytest.mark.parametrize(
    "argv, needle",
    [
        (
            ["scenarios=toy", "ratios=0,2"],
            "which is out of range; allowed: a comma-separated list of numbers in [0, 1]",
        ),
        (["scenarios=toy", "train_args=sym_ratio=0.5"], "'sym_ratio' is set by the sweep"),
        (["scenarios=toy", "train_args=num_envs=x"], "num_envs='x' is not an int"),
        (["scenarios=mars"], "has 'mars', which is unknown"),
    ],
)
def test_bad_input_exits_2_before_training(workdir, capsys, argv, needle):
    assert sweep.main(["out=sw", *argv]) == 2
    err = capsys.readouterr().err.strip()
    assert needle in err and len(err.splitlines()) == 1, err
    assert not (workdir / "sw").exists()


@pytest.mark.slow
def test_an_interrupted_sweep_continues_over_a_run_that_died_in_start_up(workdir, capsys):
    """A configuration whose run dir holds only config.json and an empty checkpoints/ (killed before its first
    checkpoint) is started again from step 0 by the next sweep call, which then goes on to the next configuration."""
    argv = ["out=sw", "scenarios=toy", "ratios=0", "seeds=1", f"train_args={TRAIN}", "progress=false"]
    assert sweep.main(argv) == 0
    run = workdir / "sw" / "toy_sym0"
    saved = (run / "config.json").read_text()
    for p in list(run.iterdir()):
        if p.name != "config.json":
            import shutil

            shutil.rmtree(p) if p.is_dir() else p.unlink()
    (run / "checkpoints").mkdir()
    capsys.readouterr()
    assert sweep.main(argv) == 0
    assert "held a run that never wrote a checkpoint; starting it again from step 0" in capsys.readouterr().err
    assert json.loads((run / "config.json").read_text()) == json.loads(saved)
    assert len(cli.read_csv(run / "metrics.csv")) == 2
