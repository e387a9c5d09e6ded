"""experiments.paper.curves on two toy runs (sym 0 and 1/2, 2 seeds, 2 checkpoints each): every checkpoint of every
seed played in one program, each summary the one experiments.evaluate gives for that policy alone, the best seed
chosen by the evaluation at the last checkpoint within best_within, a second call plays nothing, a pause resumes to
the same numbers; bad input exits 2."""

import json

import pytest

from experiments import evaluate as evaluate_cli
from experiments import train as train_cli
from experiments.common import cli
from experiments.paper import curves

TRAIN = (
    "scenario=toy num_envs=8 unroll_length=8 num_minibatches=2 num_epochs=1 episode_length=10 total_steps=256 "
    "iters_per_call=2 checkpoint_every=2 keep_checkpoints=8 num_seeds=2 progress=false"
).split()
PROTOCOL = ["episodes=4", "max_seconds=2", "seed=7", "progress=false"]


@pytest.fixture(scope="module")
def toy_runs(tmp_path_factory):
    root = tmp_path_factory.mktemp("curves")
    for name, ratio in (("r0", 0), ("r5", 0.5)):
        assert train_cli.main([*TRAIN, f"sym_ratio={ratio}", f"run_dir={root / name}", "seed=3"]) == 0
    return root


def test_every_checkpoint_and_seed_is_played_and_the_best_seed_chosen(toy_runs, tmp_path, capsys):
    runs = f"runs={toy_runs / 'r0'},{toy_runs / 'r5'}"
    assert curves.main([runs, f"out={tmp_path / 'c'}", *PROTOCOL]) == 0
    rows = cli.read_csv(tmp_path / "c" / "curves.csv")
    assert len(rows) == 2 * 2 * 2  # runs x checkpoints x seeds
    assert {(r["config"], r["iteration"], r["seed_index"]) for r in rows} == {
        (c, i, s) for c in ("toy_sym0", "toy_sym0.5") for i in ("2", "4") for s in ("0", "1")
    }
    assert [r["control_steps"] for r in rows if r["config"] == "toy_sym0"] == ["128", "128", "256", "256"]
    capsys.readouterr()
    # one stacked program gives each policy the summary it has alone
    one = next(r for r in rows if r["config"] == "toy_sym0.5" and r["iteration"] == "2" and r["seed_index"] == "1")
    assert evaluate_cli.main([f"path={one['path']}", *PROTOCOL]) == 0
    alone = json.loads(capsys.readouterr().out.splitlines()[-1])
    assert float(one["mean_duration_s"]) == pytest.approx(alone["mean_episode_duration_s"], rel=1e-6)
    assert float(one["nni"]) == pytest.approx(alone["nni"], rel=1e-5)
    best = json.loads((tmp_path / "c" / "best.json").read_text())
    for config in ("toy_sym0", "toy_sym0.5"):
        last = [r for r in rows if r["config"] == config and r["iteration"] == "4"]
        top = max(last, key=lambda r: float(r["mean_duration_s"]))
        assert best[config]["path"] == top["path"] and best[config]["seed"] == int(top["seed_index"])
        assert best[config]["control_steps"] == 256
    assert (tmp_path / "c" / "curves.png").stat().st_size > 10_000
    # a second call reuses every evaluation; best_within picks among the earlier checkpoints
    store = (tmp_path / "c" / "evaluations.jsonl").read_text()
    assert curves.main([runs, f"out={tmp_path / 'c'}", *PROTOCOL, "best_within=128"]) == 0
    assert (tmp_path / "c" / "evaluations.jsonl").read_text() == store
    assert "in one program" not in capsys.readouterr().err
    early = json.loads((tmp_path / "c" / "best.json").read_text())
    assert {b["control_steps"] for b in early.values()} == {128}
    assert all(b["path"].split("/")[-1].startswith("2@") for b in early.values())


def test_a_paused_call_resumes_to_the_same_numbers(toy_runs, tmp_path):
    runs = f"runs={toy_runs / 'r0'}"
    assert curves.main([runs, f"out={tmp_path / 'one'}", *PROTOCOL]) == 0
    pause = [f"out={tmp_path / 'two'}", f"state={tmp_path / 's.npz'}", "stop_after_seconds=1e-6"]
    codes = [curves.main([runs, *pause, *PROTOCOL])]
    assert codes[0] == 75 and (tmp_path / "s.npz").is_file()
    assert not (tmp_path / "two" / "curves.csv").exists()
    while codes[-1] == 75:
        codes.append(curves.main([runs, *pause, *PROTOCOL]))
    assert codes[-1] == 0 and not (tmp_path / "s.npz").exists()
    assert cli.read_csv(tmp_path / "two" / "curves.csv") == cli.read_csv(tmp_path / "one" / "curves.csv")


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["runs=nowhere"], "is not a training run"),
        (["runs={r0},{r0}"], "are both toy_sym0"),
        (["runs={r0}", "stop_after_seconds=5"], "needs state=<file>"),
        (["runs={r0}", "best_within=-1"], "best_within"),
    ],
)
def test_bad_input_is_one_line_and_exit_2(toy_runs, tmp_path, capsys, argv, message):
    argv = [a.format(r0=toy_runs / "r0") for a in argv]
    assert curves.main([*argv, f"out={tmp_path / 'c'}"]) == 2
    err = capsys.readouterr().err.strip()
    assert message in err and len(err.splitlines()) == 1
    assert not (tmp_path / "c").exists()


def test_a_store_line_cut_short_is_left_out_and_the_next_record_kept(tmp_path):
    store = tmp_path / "evaluations.jsonl"
    store.write_text('{"key": "a", "x": 1}\n{"key": "b", "x"')  # a process killed while writing b
    assert set(cli.stored_evaluations(store)) == {"a"}
    cli.append_evaluations(store, [{"key": "b", "x": 2}, {"key": "c", "x": 3}])
    assert {k: r["x"] for k, r in cli.stored_evaluations(store).items()} == {"a": 1, "b": 2, "c": 3}
