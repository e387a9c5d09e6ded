"""experiments.compare_runs: one figure from several run directories; bad input exits 2 and writes nothing."""

import csv
import json

import pytest

from experiments import compare_runs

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
    assert "2 runs, 5 panels" in capsys.readouterr().out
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
    assert compare_runs._action_repeat(seed, {}) == 4 and compare_runs._action_repeat(plain, {"sym_ratio": 0.5}) == 1
    out = tmp_path / "ctl.png"
    assert compare_runs.main([f"runs={seed},{plain}", f"out={out}", "x=control_steps", "metrics=nni"]) == 0
    assert out.stat().st_size > 5_000
    assert seen == [("control_steps", 4), ("control_steps", 1)]


@pytest.mark.parametrize(
    "extra, needle",
    [
        (["metrics=bogus"], "'bogus' is not a column of any run"),
        (["smooth=0"], "smooth=0 is out of range"),
        (["colour=red"], "unknown key 'colour'"),
        (["out=cmp.svg"], "must end in .png"),
        (["x=wall_time"], "x='wall_time' is unknown; allowed: one of env_steps, control_steps, iteration"),
        (["labels=one,two"], "labels= has 2 names for 1 run directories"),
        (["MISSING"], "has no metrics.csv"),
        (["runs="], "runs= is empty"),
        (["a_path_without_a_key"], "is not key=value"),
    ],
)
def test_bad_input_exits_2_with_one_line(tmp_path, capsys, extra, needle):
    a = _run_dir(tmp_path / "a", 0.0)
    extra = [f"runs={a},{tmp_path / 'nope'}" if e == "MISSING" else e for e in extra]
    given = {e.partition("=")[0] for e in extra}
    base = [arg for arg in (f"runs={a}", f"out={tmp_path / 'x.png'}") if arg.partition("=")[0] not in given]
    rc = compare_runs.main(base + extra)
    lines = [ln for ln in capsys.readouterr().err.splitlines() if ln.strip()]
    assert rc == 2 and len(lines) == 1 and needle in lines[0], lines
    assert not (tmp_path / "x.png").exists() and not list(tmp_path.glob("*.png"))
