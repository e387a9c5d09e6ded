"""The paper's experiment commands on L1 with the kernel alone, 8 envs and tiny counts: real numbers, not only files.

Episode players are shared between commands with the same env options (``experiments.common.models.player``), so
radial and noise compile once, as do table and evaluate.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from experiments import evaluate as evaluate_cli
from experiments import render
from experiments.common import cli, video
from experiments.paper import behaviour, noise, radial, table, walk

FAST = ["progress=false", "eval_envs=8"]


def _last_json(capsys) -> dict:
    return json.loads(capsys.readouterr().out.strip().splitlines()[-1])


@pytest.mark.parametrize(
    "module, argv, needle",
    [
        (radial, ["directions=0"], "directions=0 is out of range"),
        (radial, ["force_step=100", "max_force=50"], "max_force=50.0 is below force_step"),
        (radial, ["scenarios=l1,moon"], "scenarios='l1,moon' has 'moon', which is unknown"),
        (radial, ["paths=runs/none"], "path='runs/none'"),
        (noise, ["levels=0,x"], "levels='0,x' is not a comma-separated list of numbers"),
        (noise, ["levels=-5"], "which is out of range; allowed: a comma-separated list of numbers in [0, 40]"),
        (noise, ["levels=0,41"], "which is out of range; allowed: a comma-separated list of numbers in [0, 40]"),
        (behaviour, ["seconds=-1"], "seconds=-1.0 is out of range"),
        (behaviour, ["fps=0"], "fps=0 is out of range"),
        (table, ["baseline=", "l1_sym="], "no row to evaluate"),
        (table, ["scenarios=l1,l3"], "has 'l3', which is unknown"),
        (table, ["sweep=/nonexistent"], "has no best.json"),
        (table, ["stop_after_seconds=60"], "needs state=<file>"),
        (walk, ["scenarios=l1"], "has 'l1', which is unknown; allowed: a comma-separated list of walk, rotate"),
        (render, ["out=video.avi"], "does not end in .mp4"),
        (evaluate_cli, ["path=baseline", "max_seconds=0"], "max_seconds=0.0 is out of range"),
        (radial, ["out=/proc/x/radial"], "cannot be written"),
        (radial, ["bogus=1"], "unknown key 'bogus'"),
    ],
)
def test_bad_input_exits_2_with_one_line_and_writes_nothing(module, argv, needle, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert module.main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert needle in err and len(err.splitlines()) == 1, err
    assert not any(tmp_path.iterdir())


def test_largest_survived_is_the_last_level_before_the_first_failure():
    levels = np.array([100.0, 200.0, 300.0, 400.0])
    frac = np.array(
        [
            [1.0, 1.0, 0.5, 1.0],  # 0.5 is not "more than half": fails at 300, a later success ignored
            [0.0, 1.0, 1.0, 1.0],  # fails at once
            [1.0, 0.75, 1.0, 0.6],
        ]
    )  # never fails
    np.testing.assert_array_equal(radial.largest_survived(frac, levels), [200.0, 0.0, 400.0])


@pytest.mark.slow
def test_radial_and_noise_on_the_kernel_alone(tmp_path, capsys):
    out = tmp_path / "radial"
    assert (
        radial.main(
            [
                "paths=baseline",
                "scenarios=l1",
                "directions=2",
                "trials=2",
                "force_step=400",
                "max_force=1600",
                "push_time=0.3",
                "survive_seconds=1.2",
                f"out={out}",
                *FAST,
            ]
        )
        == 0
    )
    summary = _last_json(capsys)
    trials = cli.read_csv(out / "radial_trials.csv")
    frac = np.array([float(r["survived_fraction"]) for r in trials]).reshape(2, 4)
    # the kernel alone survives a 400 N push from the front and from behind; 1600 N knocks it over (docs/results.md)
    np.testing.assert_array_equal(frac[:, 0], 1.0)
    np.testing.assert_array_equal(frac[:, 3], 0.0)
    best = cli.read_csv(out / "radial.csv")
    np.testing.assert_array_equal(
        [float(r["max_force_N"]) for r in best], radial.largest_survived(frac, np.array([400.0, 800.0, 1200.0, 1600.0]))
    )
    assert summary["models"]["baseline"]["l1"]["best_force_N"] == max(float(r["max_force_N"]) for r in best)
    assert (out / "radial.png").stat().st_size > 10_000

    # noise (same env options: the compiled player is shared): the kernel reads the sensors, not the observations,
    # so without pushes the kernel alone stands to the cap at every noise level
    out = tmp_path / "noise"
    assert (
        noise.main(
            [
                "paths=baseline",
                "scenario=l1",
                "levels=0,40",
                "episodes=4",
                "max_seconds=1.5",
                "push_interval=10000",
                f"out={out}",
                *FAST,
            ]
        )
        == 0
    )
    summary = _last_json(capsys)
    rows = cli.read_csv(out / "noise.csv")
    assert [float(r["noise_pct"]) for r in rows] == [0.0, 40.0]
    for r in rows:
        assert int(r["episodes"]) == 4 and float(r["mean_duration_s"]) == pytest.approx(1.5)
        assert float(r["truncated_fraction"]) == 1.0 and float(r["nni"]) == 0.0
    assert summary["models"]["baseline"] == {"0": pytest.approx(1.5), "40": pytest.approx(1.5)}
    assert (out / "noise.png").stat().st_size > 10_000


@pytest.mark.slow
def test_table_and_evaluate_agree_on_one_protocol(tmp_path, capsys, l1_policy, untrained_policy):
    """The baseline row alone, two model rows (untrained L1 policies of two seeds) in one program; a second call
    reads the stored evaluations instead of playing again."""
    other = untrained_policy(tmp_path / "l1_untrained_seed1", seed=1)
    out = tmp_path / "table"
    protocol = ["episodes=8", "max_seconds=4", "seed=5", *FAST]
    argv = ["scenarios=l1", f"out={out}", f"l1_asym={l1_policy}", f"l1_sym={other}", *protocol]
    assert table.main(argv) == 0
    assert "l1: L1 Asym, L1 1/2 Sym (2 in one program)" in capsys.readouterr().err
    summary = json.loads((out / "summary.json").read_text())
    got = summary["rows"]["baseline"]["durations"]["l1"]
    md = (out / "table.md").read_text()
    assert f"| Baseline `baseline` | {got:.2f} (3.47) | not run (1.51) |" in md
    assert md.count("not run") >= 2 * 5  # the two L2 rows without a model
    assert evaluate_cli.main(["path=baseline", "scenario=l1", *protocol]) == 0
    ev = _last_json(capsys)
    assert ev["mean_episode_duration_s"] == got and ev["policy"] == "baseline"
    # with pushes from 2.5 s on, some episodes fall and some reach the 4 s cap; durations are whole steps
    assert 0 < ev["truncated_fraction"] < 1 and 2.5 <= got < 4.0
    assert ev["ci95_episode_duration_s"][0] < got < ev["ci95_episode_duration_s"][1]
    rows = summary["rows"]  # (the stacked program is evaluate's own: its toy tests check it against one policy alone)
    assert all(rows[row]["nni"] > 0 and 0 < rows[row]["durations"]["l1"] <= 4 for row in ("l1_asym", "l1_sym"))
    assert rows["l1_asym"]["msi_stochastic"] != rows["l1_sym"]["msi_stochastic"]  # two policies, not one twice
    lines = (out / "evaluations.jsonl").read_text().splitlines()
    assert table.main(argv) == 0
    assert "in one program" not in capsys.readouterr().err
    assert json.loads((out / "summary.json").read_text())["rows"] == rows
    assert (out / "evaluations.jsonl").read_text().splitlines() == lines


# the video part of the behaviour test runs where a headless OpenGL context can be made (CI installs Mesa's EGL and
# OSMesa in .ci/run)
HAVE_GL = video.gl_backend() is not None and video.gl_works()


@pytest.mark.slow
def test_behaviour_records_physics_of_one_episode(tmp_path, capsys):
    out = tmp_path / "behaviour"
    argv = [
        "path=baseline",
        "scenario=l1",
        "seconds=1.5",
        "push_time=1.0",
        "force=0",
        f"out={out}",
        "progress=false",
        f"video={str(HAVE_GL).lower()}",
        "width=64",
        "height=48",
        "fps=20",
    ]
    import warnings

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        assert behaviour.main(argv) == 0
    # the render child is spawned without forking this JAX process: no "os.fork() was called" warning
    assert not [w for w in caught if "fork" in str(w.message)], [str(w.message) for w in caught]
    summary = _last_json(capsys)
    from envs import registry

    steps = round(1.5 / registry.make_env("l1").dt)  # env steps of 1.5 s at the env's default policy rate
    assert summary["stood"] and summary["steps"] == steps and summary["nni_mean_before_push"] == 0.0
    rows = cli.read_csv(out / "behaviour.csv")
    assert len(rows) == steps
    g = np.array([[float(r[f"gravity_{a}"]) for a in "xyz"] for r in rows])
    np.testing.assert_allclose(np.linalg.norm(g, axis=1), 1.0, atol=1e-5)  # a unit vector in the torso frame
    assert np.all(g[:, 2] < -0.9)  # upright
    force = np.array([[float(r["foot_force_right"]), float(r["foot_force_left"])] for r in rows])
    # walking in place, the feet carry the weight on average over whole steps (0.5-1.5 s: about three steps)
    assert abs(force[round(0.5 * steps / 1.5) :].sum(axis=1).mean() - 1.0) < 0.1
    assert (out / "behaviour.png").stat().st_size > 10_000
    if HAVE_GL:
        import imageio_ffmpeg

        every = max(1, round(1.0 / (20 * 1.5 / steps)))  # every k-th env step: the nearest to fps=20 (video.py)
        frames = imageio_ffmpeg.read_frames(str(out / "behaviour.mp4"))
        meta = next(frames)
        assert tuple(meta["size"]) == (64, 48) and sum(1 for _ in frames) == -(-steps // every)
    # rendering left no OpenGL driver (Mesa's software rasteriser brings its own LLVM, which crashed XLA:CPU's
    # later compiles) in this process: it ran in a child (experiments.common.video)
    with open("/proc/self/maps") as maps:
        loaded = {line.split()[-1] for line in maps if "/" in line}
    assert not [lib for lib in loaded if any(k in lib for k in ("libLLVM", "swrast", "libEGL_mesa", "OSMesa"))]


@pytest.mark.slow
def test_walk_forward_matches_evaluate(tmp_path, capsys):
    out = tmp_path / "walk"
    protocol = ["episodes=8", "max_seconds=2", *FAST]
    assert walk.main(["paths=baseline", "scenarios=walk", "video=false", f"out={out}", *protocol]) == 0
    summary = _last_json(capsys)
    rows = cli.read_csv(out / "walk.csv")
    assert [(r["model"], r["scenario"]) for r in rows] == [("baseline", "walk")]
    assert evaluate_cli.main(["path=baseline", "scenario=walk", *protocol]) == 0
    assert _last_json(capsys)["mean_episode_duration_s"] == summary["models"]["baseline"]["walk"]
    assert 0 < float(rows[0]["mean_duration_s"]) <= 2.0
