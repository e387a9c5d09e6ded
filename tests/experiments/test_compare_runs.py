"""experiments.compare_runs: one figure from several run directories; bad input exits 2 and writes nothing."""

import csv
import json

import pytest

from experiments import compare_runs
from experiments.common import run_config as cfg_lib

COLUMNS = ["iteration", "env_steps", "episode_duration_s", "eval_episode_duration_s", "nni", "entropy", "approx_kl"]


def _run_dir(path, sym_ratio, n=30):
    path.mkdir()
    with (path / "metrics.csv").open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=COLUMNS)
        writer.writeheader()
        for i in range(1, n + 1):
            writer.writerow(
                {
                    "iteration": i,
                    "env_steps": 1024 * i,
                    "episode_duration_s": 1 + 0.1 * i,
                    "eval_episode_duration_s": 2 + 0.1 * i if i % 10 == 0 else "",
                    "nni": 0.3,
                    "entropy": 20 - 0.1 * i,
                    "approx_kl": 0.01,
                }
            )
    (path / "config.json").write_text(
        json.dumps({"scenario": "l1", "sym_ratio": sym_ratio, "seed": 0, "mirror_weight_clip": 1.0})
    )
    return path


def test_writes_one_png_for_several_runs(tmp_path, capsys):
    a, b = _run_dir(tmp_path / "a", 0.0), _run_dir(tmp_path / "b", 0.5)
    out = tmp_path / "fig" / "cmp.png"
    assert compare_runs.main([f"runs={a},{b}", f"out={out}", "smooth=5", "labels=plain,augmented"]) == 0
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and out.stat().st_size > 10_000
    assert "2 curves, 5 panels" in capsys.readouterr().out
    assert compare_runs._labels(
        [
            {"scenario": "l1", "sym_ratio": 0.5, "seed": 0, "learning_rate": 1e-4},
            {"scenario": "l1", "sym_ratio": 0.5, "seed": 0, "learning_rate": 3e-4},
        ]
    )[1].endswith("learning_rate=0.0003")


def test_x_axis_is_env_steps_or_iterations(tmp_path):
    from ppo import logger as log_lib

    rows = log_lib.read_rows(_run_dir(tmp_path / "a", 0.0, n=20) / "metrics.csv")
    x, y = log_lib.metric_series(rows, "eval_episode_duration_s", "iteration")
    assert x.tolist() == [10.0, 20.0] and y == pytest.approx([3.0, 4.0])
    x, _ = log_lib.metric_series(rows, "eval_episode_duration_s")
    assert x == pytest.approx([10 * 1024 / 1e6, 20 * 1024 / 1e6])
    out = tmp_path / "it.png"
    assert compare_runs.main([f"runs={tmp_path / 'a'}", f"out={out}", "x=iteration", "metrics=nni"]) == 0
    assert out.stat().st_size > 5_000
    x, _ = log_lib.metric_series(rows, "eval_episode_duration_s", "control_steps", action_repeat=4)
    assert x == pytest.approx([4 * 10 * 1024 / 1e6, 4 * 20 * 1024 / 1e6])  # env steps x the run's action repeat


def test_control_steps_read_each_runs_action_repeat(tmp_path, monkeypatch):
    """A seed directory of a multi-seed run takes ``env.action_repeat`` from the run's config above it; each run's
    curve is scaled by its own."""
    from ppo import logger as log_lib

    seen = []
    series = log_lib.metric_series
    monkeypatch.setattr(
        log_lib,
        "metric_series",
        lambda rows, key, x, repeat=1: seen.append((x, repeat)) or series(rows, key, x, repeat),
    )
    run = tmp_path / "held"
    run.mkdir()
    (run / "config.json").write_text(json.dumps({"scenario": "l1", "num_seeds": 2, "env": {"action_repeat": 4}}))
    seed = _run_dir(run / "seed_1", 0.5)
    (seed / "config.json").unlink()
    plain = _run_dir(tmp_path / "plain", 0.5)
    [(_, seed_config)], [(_, plain_config)] = compare_runs._curves(seed), compare_runs._curves(plain)
    assert cfg_lib.saved_action_repeat(seed_config) == 4 and cfg_lib.saved_action_repeat(plain_config) == 1
    out = tmp_path / "ctl.png"
    assert compare_runs.main([f"runs={seed},{plain}", f"out={out}", "x=control_steps", "metrics=nni"]) == 0
    assert out.stat().st_size > 5_000
    assert seen == [("control_steps", 4), ("control_steps", 1)]


@pytest.mark.parametrize(
    "extra, needle",
    [
        (["metrics=bogus"], "'bogus' is not a column of any run"),
        (["smooth=0"], "smooth=0 is out of range"),
        (["smooth=ten"], "smooth='ten' is not an int; allowed: an int >= 1"),  # the rule, not only the type
        (["x_max=inf"], "x_max='inf' is not a finite number; allowed: a float >= 0"),
        (["colour=red"], "unknown key 'colour'"),
        (["out=cmp.svg"], "must end in .png"),
        (["x=wall_time"], "x='wall_time' is unknown; allowed: one of env_steps, control_steps, iteration"),
        (["labels=one,two"], "labels= has 2 names for 1 curves"),
        (["MISSING"], "has no metrics.csv; allowed: a run directory of experiments.train, or a several-seed run"),
        (["EMPTY_LOG"], "has no rows; allowed: the log of a run with at least one iteration"),
        (["EMPTY_ITEM"], "has an empty item; allowed: a comma-separated list, one item between commas"),
        (["runs="], "runs= is empty"),
        (["a_path_without_a_key"], "is not key=value"),
    ],
)
def test_bad_input_exits_2_with_one_line(tmp_path, capsys, extra, needle):
    a = _run_dir(tmp_path / "a", 0.0)
    empty = tmp_path / "empty"
    empty.mkdir()
    (empty / "metrics.csv").write_text("")
    named = {
        "MISSING": f"runs={a},{tmp_path / 'nope'}",
        "EMPTY_ITEM": f"runs={a},,{a}",
        "EMPTY_LOG": f"runs={a},{empty}",
    }
    extra = [named.get(e, e) for e in extra]
    given = {e.partition("=")[0] for e in extra}
    base = [arg for arg in (f"runs={a}", f"out={tmp_path / 'x.png'}") if arg.partition("=")[0] not in given]
    rc = compare_runs.main(base + extra)
    lines = [ln for ln in capsys.readouterr().err.splitlines() if ln.strip()]
    assert rc == 2 and len(lines) == 1 and needle in lines[0], lines
    assert not (tmp_path / "x.png").exists() and not list(tmp_path.glob("*.png"))


def _several_seed_run(path, seeds=2, seed=3):
    """A ``num_seeds`` run as experiments.train writes it: config.json above, metrics.csv in each seed_<i>."""
    path.mkdir()
    for i in range(seeds):
        (_run_dir(path / f"seed_{i}", 0.5) / "config.json").unlink()
    (path / "config.json").write_text(
        json.dumps({"scenario": "l2", "sym_ratio": 0.5, "seed": seed, "num_seeds": seeds, "env": {"action_repeat": 4}})
    )
    return path


def test_several_seed_runs_are_labelled_from_the_run_above(tmp_path, capsys):
    """A seed_<i> folder takes its run's config with seed = the run's seed + i; the run folder itself stands for
    every seed; a folder with neither a metrics.csv nor seed folders is refused naming both."""
    run = _several_seed_run(tmp_path / "run")
    curves = compare_runs._curves(run / "seed_1")
    assert compare_runs._labels([c for _, c in curves]) == ["l2 sym 0.5 seed 4"]
    both = compare_runs._curves(run)
    assert [folder.name for folder, _ in both] == ["seed_0", "seed_1"]
    assert compare_runs._labels([c for _, c in both]) == ["l2 sym 0.5 seed 3", "l2 sym 0.5 seed 4"]
    assert all(cfg_lib.saved_action_repeat(c) == 4 for _, c in both)
    out = tmp_path / "seeds.png"
    assert compare_runs.main([f"runs={run},{run / 'seed_0'}", f"out={out}", "metrics=nni"]) == 0
    assert "3 curves, 1 panels" in capsys.readouterr().out
    assert compare_runs.main([f"runs={run}", f"out={out}", "labels=only_one"]) == 2
    assert "labels= has 1 names for 2 curves" in capsys.readouterr().err
    (run / "seed_1" / "metrics.csv").unlink()  # a seed folder without its log: the run folder is not a run
    assert compare_runs.main([f"runs={run}", f"out={tmp_path / 'no.png'}"]) == 2
    err = capsys.readouterr().err
    assert "has no metrics.csv" in err and "seed_<i>" in err and not (tmp_path / "no.png").exists()
