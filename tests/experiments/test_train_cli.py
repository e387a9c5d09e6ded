"""The training CLI end to end on the ``toy`` scenario (``envs.toy``): outputs, checkpoint, exact resume,
evaluation from a run dir, and bad input (exit 2, one line, nothing written)."""

import csv
import json
import subprocess
import sys
from pathlib import Path

import jax
import numpy as np
import pytest

from envs import base as envs_base
from envs import toy
from envs.toy import MirrorPointMass
from experiments import evaluate as evaluate_cli
from experiments import train as train_cli
from experiments.common import cli
from experiments.common import run_config as cfg_lib
from experiments.common import run_dir as run_lib
from ppo import checkpoint as ckpt_lib
from ppo.checkpoint import Checkpointer, all_finite
from ppo.trainer import make_train

REPO = Path(__file__).resolve().parents[2]
COMMON = [
    "scenario=toy",
    "num_envs=8",
    "unroll_length=8",
    "num_minibatches=2",
    "num_epochs=2",
    "episode_length=10",
    "total_steps=128",
    "seed=3",
    "sym_ratio=0.5",
    "progress=false",
    "iters_per_call=2",
    "checkpoint_every=0",
]


def _files(root: Path) -> set[str]:
    return {str(p.relative_to(root)) for p in root.rglob("*")}


def _restore(run_dir: Path):
    """(train_state, env_state, meta) of the run's latest checkpoint, restored into the trainer's own structure."""
    config = cfg_lib.from_saved(json.loads((run_dir / "config.json").read_text()))
    trainer = make_train(MirrorPointMass(), cfg_lib.ppo_config(config))
    checkpointer = Checkpointer(run_dir / "checkpoints")
    out = checkpointer.restore(None, *trainer.abstract_state())
    checkpointer.close()
    return out


@pytest.mark.parametrize(
    "argv, needle",
    [
        (["bogus=1"], "unknown key 'bogus'"),
        (["num_envs=abc"], "num_envs='abc' is not an int"),
        (["sym_ratio=1.5"], "sym_ratio=1.5 is out of range; allowed: a float in [0, 1]"),
        (["sym_ratio=-0.1"], "sym_ratio"),
        (["dual_clip=0.5"], "dual_clip=0.5 is out of range; allowed: 0 (off) or a float > 1"),
        (["scenario=mars"], "scenario='mars' is unknown; allowed: l1, l2, t1, walk, rotate, toy"),
        (["progress=maybe"], "progress"),
        (["num_minibatches=3"], "num_minibatches=3 does not divide"),
        (["nokey"], "is not key=value"),
        (["resume=true"], "resume=true needs run_dir"),
        (["scenario=toy", "env.bogus=1"], "rejected by make_env"),
        (["scenario=toy", "env.push..force=1"], "is not a valid env override"),
        (["mirror_logprob=both"], "mirror_logprob='both' is unknown; allowed: one of copy, recompute"),
        (["min_std=0.9"], "min_std=0.9 is out of range; allowed: a float in (0, 0.15]"),
        (["num_seeds=0"], "num_seeds=0 is out of range"),
        (["scenario=l1", "env.obs_noise=0.5"], "obs_noise=0.5 must be >= 1"),
        (["hidden_sizes=64,,64"], "hidden_sizes='64,,64' is not a comma-separated list of ints"),
        (["hidden_sizes=,64"], "hidden_sizes=',64' is not a comma-separated list of ints"),
        (["hidden_sizes=64 64"], "hidden_sizes='64 64' is not a comma-separated list of ints"),
    ],
)
def test_bad_input_exits_2_with_one_line_and_writes_nothing(workdir, capsys, argv, needle):
    before = _files(workdir)
    rc = train_cli.main(argv + ["run_dir=out"] if argv != ["resume=true"] else argv)
    err = capsys.readouterr().err
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert rc == 2 and len(lines) == 1 and needle in lines[0], err
    assert _files(workdir) == before


@pytest.mark.slow
def test_bad_input_through_the_real_entry_point(tmp_path):
    proc = subprocess.run(
        [sys.executable, "-m", "experiments.train", "sym_ratio=2", f"run_dir={tmp_path / 'r'}"],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 2
    assert proc.stderr.strip().splitlines() == ["error: sym_ratio=2.0 is out of range; allowed: a float in [0, 1]"]
    assert "Failed to import" not in proc.stdout + proc.stderr  # MJX's optional-Warp notices are filtered
    assert not (tmp_path / "r").exists()


@pytest.mark.slow
def test_train_checkpoint_resume_is_bit_identical(workdir, capsys):
    root = workdir
    # A: uninterrupted, 2 iterations in one host call, evaluation at the end
    assert train_cli.main(COMMON + ["run_dir=A", "eval_every=2", "env.nan_reward=false"]) == 0
    # B: stopped after the first iteration (checkpointed there), then resumed
    assert train_cli.main(COMMON + ["run_dir=B", "eval_every=0", "stop_after_steps=64"]) == 0
    assert sorted(p.name for p in (root / "B" / "checkpoints").iterdir() if p.name.isdigit()) == ["1"]
    b_files = _files(root / "B")
    capsys.readouterr()
    assert train_cli.main(["resume=true", "run_dir=B", "sym_ratio=0.25"]) == 2  # not a resume-mutable key
    assert "sym_ratio cannot change on resume" in capsys.readouterr().err
    assert _files(root / "B") == b_files
    assert train_cli.main(COMMON + ["run_dir=A"]) == 2  # a run dir is never overwritten
    # stop_after_steps counts the run's env steps from its start: a resume already there trains nothing
    assert train_cli.main(["resume=true", "run_dir=B", "stop_after_steps=64"]) == 0
    assert "(iteration 1, 64 env steps)" in "".join(capsys.readouterr())
    assert train_cli.main(["resume=true", "run_dir=B"]) == 0

    state_a, env_a, meta_a = _restore(root / "A")
    state_b, env_b, meta_b = _restore(root / "B")
    assert meta_a["iteration"] == meta_b["iteration"] == 2
    assert int(state_a.iteration) == 2 and int(state_a.env_steps) == 128 and int(state_a.num_updates) == 8
    for x, y in zip(jax.tree.leaves((state_a, env_a)), jax.tree.leaves((state_b, env_b))):
        np.testing.assert_array_equal(np.asarray(x), np.asarray(y))
    assert all_finite((state_a, env_a))

    # run-dir contents
    config = json.loads((root / "A" / "config.json").read_text())
    assert config["sym_ratio"] == 0.5 and config["num_envs"] == 8 and config["scenario"] == "toy"
    assert config["env"] == {"nan_reward": False}  # an env.<option> reached the run's config
    rows = list(csv.DictReader((root / "A" / "metrics.csv").open()))
    assert [int(r["iteration"]) for r in rows] == [2]
    for col in (
        "episode_duration_s",
        "episode_return",
        "nni",
        "loss",
        "value_loss",
        "approx_kl",
        "clip_frac",
        "entropy",
        "steps_per_s",
        "nan_skips",
        "eval_episode_duration_s",
    ):
        assert rows[0][col] != "", col
    assert int(rows[0]["minibatch_samples"]) == 32 + 16  # 64 samples / 2 minibatches, + 1/2 mirrored
    rows_b = list(csv.DictReader((root / "B" / "metrics.csv").open()))
    assert [int(r["iteration"]) for r in rows_b] == [1, 2]
    assert (root / "A" / "learning_curve.png").stat().st_size > 1000
    assert any((root / "A" / "tb").glob("events.out.tfevents.*"))

    # the policy loads from the run dir for evaluation
    capsys.readouterr()
    assert evaluate_cli.main(["path=A", "episodes=10", "eval_envs=5", "max_seconds=0.5", "progress=false"]) == 0
    summary = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert summary["episodes"] == 10 and summary["iteration"] == 2
    assert 0 < summary["mean_episode_length"] <= 10
    np.testing.assert_allclose(summary["mean_episode_duration_s"], summary["mean_episode_length"] * toy.DT)
    assert evaluate_cli.main(["path=nowhere"]) == 2


def test_eval_seconds_caps_the_evaluation_apart_from_training(workdir, capsys):
    """The in-training evaluation's episodes run to ``eval_seconds`` (0: the training cap, ``episode_length``)."""
    rows = {}
    for cap in (0.0, 2.0):  # the training cap is 10 toy steps = 0.5 s
        run = f"E{int(cap)}"
        assert train_cli.main(COMMON + [f"run_dir={run}", "eval_every=2", "eval_envs=4", f"eval_seconds={cap}"]) == 0
        rows[cap] = list(csv.DictReader((workdir / run / "metrics.csv").open()))[-1]
    assert float(rows[0.0]["eval_episode_duration_s"]) <= 10 * toy.DT + 1e-9
    assert 10 * toy.DT < float(rows[2.0]["eval_episode_duration_s"]) <= 2.0 + 1e-9  # the toy outlives 0.5 s


def test_every_setting_is_one_cli_key_away_and_in_help(capsys):
    """Each PPOConfig and RunOptions field is a CLI key under its own name, listed in --help with its default and
    meaning, and a changed key changes exactly its field (nothing is dropped or renamed on the way)."""
    import dataclasses

    from ppo.config import PPOConfig, RunOptions

    assert train_cli.main(["--help"]) == 0
    text = capsys.readouterr().out
    base = cfg_lib.default_config("cpu")
    for cls, build in ((PPOConfig, cfg_lib.ppo_config), (RunOptions, cfg_lib.run_options)):
        ref = build(base)
        fields = {f.name for f in dataclasses.fields(cls)}
        for f in dataclasses.fields(cls):
            key, value = f.name, base[f.name]
            listed = dict(cli.help_keys(cfg_lib.default_config()))[key]
            assert f"  {key}={listed}  -- {f.metadata['doc']} [{f.metadata['rule'].allowed}]" in text, key
            new = {
                bool: lambda v: not v,
                int: lambda v: v * 2 if v > 0 else v + 2,
                float: lambda v: v * 0.5 if v > 0 else 0.3,
                tuple: lambda v: v + (7,),
                str: lambda v: [
                    c
                    for c in ("copy", "recompute", "relu", "adaptive", "linear", "high", "l2", "b_asym", "x")
                    if c != v and cfg_lib.RULES[key](c)
                ][0],
            }[type(value)](value)
            raw = ",".join(map(str, new)) if isinstance(new, tuple) else str(new)
            changed = build(cfg_lib.apply_overrides(base, [(key, raw)]))
            diff = {name for name in fields if getattr(changed, name) != getattr(ref, name)}
            assert diff == {key}, (key, diff)


def _same_summary(a: dict, b: dict) -> bool:
    """Two evaluation summaries equal but for ``path``, numbers to round-off (a mean may round differently in another
    batch)."""
    keys = (set(a) | set(b)) - {"path"}
    close = lambda x, y: x == pytest.approx(y, rel=1e-5) if isinstance(y, (int, float, list)) else x == y
    return all(k in a and k in b and close(a[k], b[k]) for k in keys)


@pytest.mark.slow
def test_several_seeds_log_per_seed_and_evaluate_by_index(workdir, capsys):
    root = workdir
    assert train_cli.main(COMMON + ["run_dir=K", "num_seeds=2", "eval_every=2"]) == 0
    for i in (0, 1):
        rows = list(csv.DictReader((root / "K" / f"seed_{i}" / "metrics.csv").open()))
        assert [int(r["iteration"]) for r in rows] == [2] and rows[0]["msi"] != "" and rows[0]["mirror_loss"] != ""
        assert rows[0]["eval_episode_duration_s"] != ""
    err = capsys.readouterr().err  # what a first run tells its user: the compile, then where the run is and what next
    assert "compiling the init, the training step (2 iterations per call) and the evaluation at once" in err
    assert err.index("compiling the init") < err.index("compiled in") < err.index('{"iteration"')
    assert "run: K (iteration 2, 128 env steps)" in err and "last evaluation:" in err
    assert "next: python -m experiments.evaluate path=K@0" in err and "experiments.render" not in err  # the toy
    summaries = []
    for i in (0, 1):
        assert evaluate_cli.main(["path=K", "episodes=8", f"seed_index={i}", "max_seconds=0.5", "progress=false"]) == 0
        summaries.append(json.loads(capsys.readouterr().out.strip().splitlines()[-1]))
        assert 0.0 <= summaries[-1]["msi_deterministic"] <= 2.0 and "msi_stochastic" in summaries[-1]
    assert summaries[0]["mean_return"] != summaries[1]["mean_return"]  # two different policies
    assert evaluate_cli.main(["path=K", "seed_index=2"]) == 2
    assert "seed_index=2 is out of range" in capsys.readouterr().err
    assert evaluate_cli.main(["path=K@3"]) == 2  # the message names the path as typed, its @3 with it
    assert "path='K@3': seed 3 is out of range; allowed: 0..1" in capsys.readouterr().err
    # both seeds stacked in one program: each on the same episodes as alone, the same numbers (the toy is exact)
    assert evaluate_cli.main(["path=K@0,K@1", "episodes=8", "max_seconds=0.5", "progress=false"]) == 0
    lines = [json.loads(ln) for ln in capsys.readouterr().out.splitlines() if ln.startswith("{")]
    assert [(r["path"], r["seed_index"]) for r in lines] == [("K@0", 0), ("K@1", 1)]
    for alone, stacked in zip(summaries, lines):
        assert _same_summary(stacked, alone)
    # one seed exported as a policies/ folder (policy and meta only) plays exactly as the seed of the run
    from experiments import export as export_cli

    eval_file = workdir / "k1.json"
    eval_file.write_text(json.dumps(summaries[1]) + "\n")
    assert export_cli.main(["path=K@1", "out=pol/k1", "card=CPU test", f"eval={eval_file}"]) == 0
    assert not list((workdir / "pol" / "k1").rglob("train_state")) and (workdir / "pol/k1/README.md").is_file()
    assert json.loads((workdir / "pol/k1/config.json").read_text())["num_seeds"] == 1
    capsys.readouterr()
    assert evaluate_cli.main(["path=pol/k1", "episodes=8", "max_seconds=0.5", "progress=false"]) == 0
    exported = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert _same_summary({**exported, "seed_index": 1}, summaries[1])
    # the card's command, run as printed, measures the card's figure again
    card = (workdir / "pol/k1/README.md").read_text()
    [again] = [ln.split()[3:] for ln in card.splitlines() if ln.startswith("    python -m experiments.evaluate ")]
    assert evaluate_cli.main([*again, "progress=false"]) == 0
    repeated = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert repeated["mean_episode_duration_s"] == summaries[1]["mean_episode_duration_s"]
    assert f"**{summaries[1]['mean_episode_duration_s']:.2f} s**" in card
    # the folder loads and acts from its own files alone: ppo.policy in a child process that never imports experiments
    import subprocess
    import sys

    from ppo import policy as policy_lib

    child = (
        "import json, sys; import numpy as np; from ppo import policy; p = policy.load(sys.argv[1]); "
        "obs = np.linspace(-1, 1, 3 * p.spec['obs_size']).reshape(3, -1); "
        "print(json.dumps({'act': np.asarray(p.act(obs)).tolist(), "
        "'experiments': sorted(m for m in sys.modules if m.split('.')[0] == 'experiments')}))"
    )
    repo = Path(__file__).resolve().parents[2]
    folder = str(workdir / "pol" / "k1")
    out = subprocess.run([sys.executable, "-c", child, folder], cwd=repo, capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr[-2000:]
    played = json.loads(out.stdout.strip().splitlines()[-1])
    assert played["experiments"] == []
    seed1 = policy_lib.load(workdir / "K", seed_index=1)  # seed 1 of the run, sliced from its stacked checkpoint
    obs = np.linspace(-1, 1, 3 * seed1.spec["obs_size"]).reshape(3, -1)
    np.testing.assert_allclose(played["act"], np.asarray(seed1.act(obs)), rtol=1e-6, atol=1e-7)
    assert not np.allclose(played["act"], np.asarray(policy_lib.load(workdir / "K", seed_index=0).act(obs)))
    assert export_cli.main(["path=K@1", "out=pol/k1"]) == 2  # never over an existing folder
    assert "already exists" in capsys.readouterr().err
    assert export_cli.main(["path=K@1", "out=/proc/x"]) == 2  # the message names what was typed
    assert "out='/proc/x' cannot be written (/proc is not a writable folder)" in capsys.readouterr().err
    # an eval= the card cannot stand on: one line, exit 2, no folder written
    stacked = workdir / "both.txt"  # evaluate path=K@0,K@1's output: seed 1's line is picked for seed 1's card
    stacked.write_text("".join(json.dumps(r) + "\n" for r in lines))
    assert export_cli.main(["path=K@1", "out=pol/k1b", f"eval={stacked}"]) == 0
    assert f"{summaries[1]['mean_episode_duration_s']:.2f} s" in (workdir / "pol/k1b/README.md").read_text()
    for content, needle in (
        ('x\n{"episodes": 16, oops\n', "line 2 is not JSON"),
        ('{"seed": 7}\n', "line 1 has no scenario, seed_index"),
        (
            json.dumps(summaries[0]) + "\n",
            "evaluates seed 0 at iteration 2, 128 env steps, not this policy (seed 1 at iteration 2, 128 env steps)",
        ),
    ):
        bad = workdir / "bad.txt"
        bad.write_text(content)
        assert export_cli.main(["path=K@1", "out=pol/bad", f"eval={bad}"]) == 2
        err = [ln for ln in capsys.readouterr().err.splitlines() if ln.strip()]
        assert len(err) == 1 and needle in err[0], err
        assert not (workdir / "pol" / "bad").exists()
    for bad, needle in (("K@0,baseline", "path=baseline is evaluated alone"), ("K@0,", "has an empty entry")):
        assert evaluate_cli.main([f"path={bad}", "episodes=8", "progress=false"]) == 2
        err = [ln for ln in capsys.readouterr().err.splitlines() if ln.strip()]
        assert len(err) == 1 and needle in err[0], err


def test_unwritable_run_dir_and_resume_shorthand(workdir, capsys):
    assert train_cli.main(["scenario=toy", "run_dir=/proc/x/run"]) == 2
    err = [ln for ln in capsys.readouterr().err.splitlines() if ln.strip()]
    assert len(err) == 1 and "run_dir='/proc/x/run' cannot be written" in err[0]
    assert run_lib.resume_shorthand([("resume", "runs/a"), ("seed", "1")]) == [
        ("resume", "true"),
        ("run_dir", "runs/a"),
        ("seed", "1"),
    ]
    assert run_lib.resume_shorthand([("resume", "false")]) == [("resume", "false")]
    assert train_cli.main(["resume=nowhere"]) == 2
    assert "resume='nowhere' has no config.json" in capsys.readouterr().err  # the key the user typed
    assert train_cli.main(["resume=true", "run_dir=nowhere"]) == 2
    assert "run_dir='nowhere' has no config.json" in capsys.readouterr().err


def test_nested_env_overrides_reach_make_env():
    config = cfg_lib.apply_overrides(
        cfg_lib.default_config("cpu"), [("env.push.force", "(900,900)"), ("env.obs_noise", "1.2")]
    )
    assert cfg_lib.env_overrides(config) == {"push.force": (900, 900), "obs_noise": 1.2}


@pytest.mark.slow
def test_resume_passes_over_a_damaged_latest_checkpoint(workdir, capsys):
    """keep_checkpoints retention; a truncated latest step: resume warns in one line, continues from the step before,
    ends bit-identical to an undamaged run, and the CSV has no stale or duplicate rows."""
    root = workdir
    args = [a for a in COMMON if not a.startswith(("total_steps", "checkpoint_every", "iters_per_call"))]
    args += ["total_steps=256", "checkpoint_every=1", "iters_per_call=1", "keep_checkpoints=2"]
    for name in ("A", "B"):
        assert train_cli.main(args + [f"run_dir={name}"]) == 0
    steps = sorted(int(p.name) for p in (root / "B" / "checkpoints").iterdir() if p.name.isdigit())
    assert steps == [3, 4]  # two kept
    damaged = max(
        (p for p in (root / "B" / "checkpoints" / "4" / "train_state").rglob("*") if p.is_file()),
        key=lambda p: p.stat().st_size,
    )
    damaged.write_bytes(damaged.read_bytes()[: damaged.stat().st_size // 3])
    capsys.readouterr()
    assert train_cli.main(["resume=B"]) == 0
    err = capsys.readouterr().err
    warnings = [line for line in err.splitlines() if line.startswith("WARNING: checkpoint step 4")]
    assert len(warnings) == 1 and "trying step 3" in warnings[0], err
    reason = warnings[0].split("; moved to ")[0]  # the item named, no cut TensorStore fragment
    assert "(train_state: " in reason and len(reason) < 120 and "TensorStore" not in warnings[0], warnings
    assert "resumed from iteration 3" in err
    state_a, env_a, _ = _restore(root / "A")
    state_b, env_b, _ = _restore(root / "B")
    for x, y in zip(jax.tree.leaves((state_a, env_a)), jax.tree.leaves((state_b, env_b))):
        np.testing.assert_array_equal(np.asarray(x), np.asarray(y))
    rows = list(csv.DictReader((root / "B" / "metrics.csv").open()))
    assert [int(r["iteration"]) for r in rows] == [1, 2, 3, 4]


def test_importing_the_commands_starts_no_backend():
    """``jax.distributed.initialize`` must run before any backend starts: importing the training command (and the
    envs, the trainer and the other commands with it) may not start one."""
    code = (
        "import experiments.train, experiments.evaluate, experiments.sweep, experiments.compare_runs\n"
        "from jax._src import xla_bridge\n"
        "print(sorted(xla_bridge._backends))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300, check=True)
    assert out.stdout.strip() == "[]", out.stdout + out.stderr


def test_the_policy_rate_travels_to_every_scenario_and_the_scene_options_do_not():
    from experiments.common.models import Model

    env = {"action_repeat": 4, "privileged_obs": True, "obs_noise": 1.2, "push": {"force": [900, 900]}}
    model = Model(path="run", label="run", train_cfg={"scenario": "l1", "env": env}, act_args=(), meta={})
    assert model.env_options("l1") == {
        "action_repeat": 4,
        "privileged_obs": True,
        "obs_noise": 1.2,
        "push.force": [900, 900],
    }
    # another scene: only how the policy acts (its rate; the observation its saved normaliser has statistics for)
    assert model.env_options("t1") == {"action_repeat": 4, "privileged_obs": True}
    assert model.env_options("t1", {"action_repeat": 1}) == {"action_repeat": 1, "privileged_obs": True}
    baseline = Model(path="baseline", label="baseline", train_cfg=None, act_args=(), meta={})
    assert baseline.env_options("l2") == {}


def test_a_fresh_robot_run_records_the_envs_policy_rate_and_a_resumed_one_keeps_its_own(tmp_path):
    """A fresh COMAN run records the env's default rate in its resolved config (config.json); a given value wins;
    the toy has no such option; a run saved before the option existed resumes at the rate it had, 200 Hz."""
    rate = envs_base.default_config().action_repeat
    assert train_cli.parse([("scenario", "l1")]).env.to_dict() == {"action_repeat": rate}
    given = train_cli.parse([("scenario", "t1"), ("env.action_repeat", "1"), ("env.obs_noise", "1.2")])
    assert given.env.to_dict() == {"action_repeat": 1, "obs_noise": 1.2}
    assert train_cli.parse([("scenario", "toy")]).env.to_dict() == {}
    saved = cfg_lib.to_json_dict(cfg_lib.apply_overrides(cfg_lib.default_config(), [("scenario", "l1")]))
    del saved["format_version"]  # a run from before the option (format version 0): the paper's 200 Hz policy
    assert saved["env"] == {}
    (tmp_path / "config.json").write_text(json.dumps(saved))
    resumed = train_cli.parse([("resume", "true"), ("run_dir", str(tmp_path))])
    assert resumed.env.to_dict() == {"action_repeat": 1} and resumed.scenario == "l1"


def test_the_library_defaults_are_a_consistent_pair():
    """``PPOConfig()`` and ``registry.make_env("l1")`` agree: the env's default policy rate (the one place it is
    decided) is the 50 Hz that the rate-dependent defaults are stated for (a 2 s discount horizon, 0.16 s rollouts,
    the paper's 50M control steps); the trainer and the CLI add no rate of their own."""
    from envs import registry
    from ppo.config import PPOConfig

    env, config = registry.make_env("l1"), PPOConfig()
    assert env.action_repeat == envs_base.default_config().action_repeat == 4
    assert env.dt == pytest.approx(0.02)
    assert env.dt / (1.0 - config.discount) == pytest.approx(2.0)
    assert config.unroll_length * env.dt == pytest.approx(0.16)
    assert config.total_steps * env.action_repeat == 50_000_000
    assert train_cli.parse([("scenario", "l1")]).env.action_repeat == env.action_repeat


@pytest.mark.slow
def test_resume_from_a_checkpoint_without_env_state_trains_on_from_its_weights(workdir, capsys):
    """A portable archive (``bench/gpu.sh side`` drops the env state) resumes from its training state with fresh
    episodes: the iteration, step and update counters continue, the episodes do not."""
    import shutil

    assert train_cli.main(COMMON + ["run_dir=B", "eval_every=0", "stop_after_steps=64"]) == 0
    shutil.copytree(workdir / "B", workdir / "C")
    shutil.rmtree(workdir / "C" / "checkpoints" / "1" / "env_state")
    (workdir / "C" / "checkpoints" / "1" / ckpt_lib.ENV_STATE_DROPPED).touch()  # left out on purpose
    state_1, env_none, _ = _restore(workdir / "C")
    assert env_none is None and int(state_1.iteration) == 1
    capsys.readouterr()
    assert train_cli.main(["resume=true", "run_dir=B"]) == 0
    assert train_cli.main(["resume=true", "run_dir=C"]) == 0
    assert "the checkpoint holds no env state: fresh episodes" in capsys.readouterr().err
    state_b, env_b, _ = _restore(workdir / "B")
    state_c, env_c, meta_c = _restore(workdir / "C")
    assert meta_c["iteration"] == 2 and int(state_c.env_steps) == 128 and int(state_c.num_updates) == 8
    assert all_finite((state_c, env_c))
    # other episodes, hence another update from the same iteration-1 weights
    assert not np.array_equal(np.asarray(env_b.obs), np.asarray(env_c.obs))
    leaves_b, leaves_c = jax.tree.leaves(state_b.params), jax.tree.leaves(state_c.params)
    assert any(not np.array_equal(np.asarray(x), np.asarray(y)) for x, y in zip(leaves_b, leaves_c))


@pytest.mark.slow
def test_resume_without_env_state_carries_the_episode_ages_on(workdir, capsys):
    """No reset wave after a portable archive's resume: the fresh episodes start at the ages, running episode totals
    (and, on the COMAN envs, push phases) the envs had at the stop (``envs.wrappers.carry_clock``), not all at age
    0; only the physical states are new. 32 toy envs over 16 iterations of 8 steps, no cap within them: the ages
    spread by the envs' wall hits, which is all the comparison needs."""
    import shutil

    from ppo import train_loop

    args = ["num_envs=32", "total_steps=4096", "episode_length=1000", "eval_every=0"]
    assert train_cli.main(COMMON + args + ["run_dir=B"]) == 0
    shutil.copytree(workdir / "B", workdir / "C")
    step_dir = workdir / "C" / "checkpoints" / "16"
    shutil.rmtree(step_dir / "env_state")
    (step_dir / ckpt_lib.ENV_STATE_DROPPED).touch()  # what bench/gpu.sh side's archive keeps: env_clock, no env_state
    assert (step_dir / "env_clock").is_dir()
    _, before, _ = _restore(workdir / "B")

    config = cfg_lib.from_saved(json.loads((workdir / "C" / "config.json").read_text()))
    trainer = make_train(MirrorPointMass(), cfg_lib.ppo_config(config))
    assert train_loop.clock_keys(trainer)[0] == "steps"
    checkpointer = Checkpointer(workdir / "C" / "checkpoints")
    lines = []
    after = train_loop._fresh_episodes(trainer, checkpointer, 3, 16, lines.append)
    checkpointer.close()
    assert "at the saved ages" in lines[0]
    ages_before, ages_after = np.asarray(before.info["steps"]), np.asarray(after.info["steps"])
    assert np.unique(ages_before).size > 1  # a spread of ages, so that a reset wave (all 0) would show
    np.testing.assert_array_equal(ages_after, ages_before)  # each env's age, hence the whole distribution
    for key in ("length", "return"):
        np.testing.assert_array_equal(
            np.asarray(after.info["episode_metrics"][key]), np.asarray(before.info["episode_metrics"][key])
        )
    assert not np.array_equal(np.asarray(after.obs), np.asarray(before.obs))  # new physical states
    assert train_cli.main(["resume=true", "run_dir=C", "total_steps=4352"]) == 0
    assert "fresh episodes" in capsys.readouterr().err


def test_a_preset_sets_its_arm_and_a_typed_key_wins():
    """``preset=<name>`` applies every arm key of ``ppo.presets`` (so its meaning does not move with the defaults),
    a key typed beside it wins, and the name is kept in the config that config.json is written from; every preset
    passes the settings' own checks."""
    from ppo.presets import ARM_KEYS, PRESETS

    config = train_cli.parse([("preset", "b_asym"), ("num_envs", "16")])
    assert config.preset == "b_asym" and config.num_envs == 16  # typed beside it: wins
    assert (config.sym_ratio, config.desired_kl, config.mirror_loss_coef) == (0.0, 0.03, 0.0)
    assert cfg_lib.to_json_dict(config)["preset"] == "b_asym"
    for name, (_, arm) in PRESETS.items():
        parsed = train_cli.parse([("preset", name)])
        assert {k: parsed[k] for k in ARM_KEYS} == arm, name
    assert train_cli.parse([]).preset == ""  # none unless asked


@pytest.mark.slow
def test_the_readmes_python_example_trains_and_evaluates_the_toy(workdir, capsys):
    """The README's Python block, run exactly as printed: a run folder, metrics rows, a policy that acts, an
    evaluation summary (the same numbers as the command's JSON line)."""
    readme = (Path(__file__).resolve().parents[2] / "README.md").read_text()
    block = readme.split("<!-- python-api:", 1)[1].split("```python\n", 1)[1].split("```", 1)[0]
    assert len([ln for ln in block.splitlines() if ln.strip()]) == 5  # the five lines the README promises
    scope: dict = {}
    exec(compile(block, "README.md", "exec"), scope)  # the README's own example
    result, summary = scope["result"], scope["summary"]
    assert result.code == 0 and (workdir / "runs/api_toy/config.json").is_file() and result.policy is not None
    assert int(result.metrics[-1]["env_steps"]) >= 4096 and summary["episodes"] == 8
    printed = capsys.readouterr().out.splitlines()
    assert printed[-1] == f"{summary['mean_episode_duration_s']} {summary['ci95_episode_duration_s']}"
    assert evaluate_cli.main([f"path={result.run_dir}", "episodes=8", "max_seconds=1", "progress=false"]) == 0
    assert json.loads(capsys.readouterr().out.strip().splitlines()[-1]) == summary  # the command's own line
    with pytest.raises(cfg_lib.ConfigError, match="total_steps=-1 is out of range"):
        train_cli.run(scenario="toy", total_steps=-1, run_dir="runs/bad")
    assert not (workdir / "runs/bad").exists()
