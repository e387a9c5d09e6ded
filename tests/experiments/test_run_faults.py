"""Runs that survive faults (toy scenario, seconds each): the run-dir lock, folders that died before their first
checkpoint, exit codes of signals, logs that cannot be wiped, a full disk, damaged and corrupt files, and the CLI's
one-line refusals (duplicate keys, close keys, the seed range)."""

import csv
import errno
import json
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

from experiments import compare_runs
from experiments import evaluate as evaluate_cli
from experiments import sweep as sweep_cli
from experiments import train as train_cli
from experiments.common import multihost
from experiments.common import run_config as cfg_lib
from experiments.common.run_lock import FolderLock
from ppo import checkpoint as ckpt_lib

REPO = Path(__file__).resolve().parents[2]
SMALL = {
    "scenario": "toy",
    "num_envs": 8,
    "unroll_length": 8,
    "num_minibatches": 2,
    "num_epochs": 2,
    "episode_length": 10,
    "total_steps": 128,
    "seed": 3,
    "progress": "false",
    "iters_per_call": 1,
    "checkpoint_every": 1,
}
COMMON = [f"{k}={v}" for k, v in SMALL.items()]


def args(**over) -> list[str]:
    """COMMON with some keys replaced (each key once)."""
    return [f"{k}={v}" for k, v in {**SMALL, **over}.items()]


def _err_lines(capsys) -> list[str]:
    return [ln for ln in capsys.readouterr().err.splitlines() if ln.strip()]


def _rows(path: Path) -> list[int]:
    return [int(r["iteration"]) for r in csv.DictReader(path.open())]


@pytest.mark.slow
def test_a_locked_run_dir_is_refused_and_a_dead_owners_lock_taken_over(workdir, capsys):
    lock = FolderLock(workdir / "R")  # another command holding the folder (a second open file: flock conflicts)
    assert train_cli.main(COMMON + ["run_dir=R"]) == 2
    err = _err_lines(capsys)
    assert len(err) == 1 and "run_dir='R' is in use by another command (pid " in err[0], err
    assert sorted(p.name for p in (workdir / "R").iterdir()) == [".lock"]  # nothing else written
    assert sweep_cli.main(["out=R", "scenarios=toy", "ratios=0", "seeds=1", "train_args=num_envs=8"]) == 2
    assert "R' is in use by another command" in _err_lines(capsys)[0]
    lock.release()
    # a lock file left by a process that died (kill -9, power loss): its line is there, its flock is not
    (workdir / "R" / ".lock").write_text("pid 999999 on elsewhere since 2026-01-01 00:00:00")
    assert train_cli.main(args(run_dir="R", total_steps=64)) == 0
    err = capsys.readouterr().err
    assert "was locked by pid 999999 on elsewhere since 2026-01-01 00:00:00, which is no longer running" in err
    assert (workdir / "R" / ".lock").read_text() == ""  # released at the end


@pytest.mark.slow
def test_a_run_that_died_before_its_first_checkpoint_starts_again(workdir, capsys):
    """config.json and an empty checkpoints/ (out of memory, Ctrl-C or kill -9 in start-up): a fresh start and a
    resume both start it again from step 0, the resume with the saved stop_after_steps (a restart is the run it
    was); an interrupted sweep continues there."""
    saved = {"F": {"total_steps": 64}, "S": {"total_steps": 128, "stop_after_steps": 64}}
    for name, argv in (("F", args(run_dir="F", total_steps=64)), ("S", ["resume=S"])):
        (workdir / name / "checkpoints").mkdir(parents=True)
        (workdir / name / "config.json").write_text(
            json.dumps(
                cfg_lib.to_json_dict(
                    cfg_lib.apply_overrides(
                        cfg_lib.default_config("cpu"), cfg_lib.split_args(args(**saved[name], run_dir=name))
                    )
                )
            )
        )
        (workdir / name / "metrics.csv").write_text("iteration\n1\n")
        assert train_cli.main(argv) == 0, capsys.readouterr().err
        err = capsys.readouterr().err
        assert "held a run that never wrote a checkpoint; starting it again from step 0" in err
        assert [p.name for p in (workdir / name / "checkpoints").iterdir() if p.name.isdigit()] == ["1"]
        abandoned = next((workdir / name).glob("abandoned_*"))
        assert (abandoned / "metrics.csv").read_text() == "iteration\n1\n"  # the dead start's log kept aside
        assert _rows(workdir / name / "metrics.csv") == [1]


@pytest.mark.slow
def test_sigterm_stops_at_a_chunk_with_a_checkpoint_and_exit_143(tmp_path):
    run = tmp_path / "run"
    argv = [sys.executable, "-m", "experiments.train", *args(total_steps=64000, checkpoint_every=0, run_dir=run)]
    proc = subprocess.Popen(argv, cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.time() + 240
    while time.time() < deadline and not ((run / "metrics.csv").exists() and len(_rows(run / "metrics.csv")) >= 2):
        time.sleep(0.5)
    proc.send_signal(signal.SIGTERM)
    out, err = proc.communicate(timeout=120)
    assert proc.returncode == 143, err
    assert "Traceback" not in err
    assert "SIGTERM: stopping after this chunk" in err
    steps = [int(p.name) for p in (run / "checkpoints").iterdir() if p.name.isdigit()]
    assert steps and max(steps) == max(_rows(run / "metrics.csv"))  # the checkpoint is where the log ends


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("localhost", 0))
        return s.getsockname()[1]


def _two_processes(cwd: Path, extra: list[str]) -> list[subprocess.CompletedProcess]:
    """The same training command as processes 0 and 1 of one ``jax.distributed`` job on this host (CPU, gloo)."""
    common = [sys.executable, "-m", "experiments.train", *args(total_steps=64), "distributed=true", "num_processes=2"]
    common += [f"coordinator_address=localhost:{_free_port()}", *extra]
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    procs = [
        subprocess.Popen(common + [f"process_id={i}"], cwd=cwd, env=env, stderr=subprocess.PIPE, text=True)
        for i in (0, 1)
    ]
    try:
        errs = [p.communicate(timeout=240)[1] for p in procs]
    finally:
        for p in procs:
            p.kill()
    return [subprocess.CompletedProcess(p.args, p.returncode, "", err) for p, err in zip(procs, errs)]


def _errors(err: str) -> list[str]:
    return [ln for ln in err.splitlines() if ln.startswith(("error:", "Traceback"))]


@pytest.mark.slow
def test_multi_host_processes_refuse_or_start_together(tmp_path):
    """Only process 0 claims the run dir (and names it): a refusal there is every process's one line and exit 2 (the
    others used to go on into training and fail in a collective); a free folder is one run for all of them."""
    lock = FolderLock(tmp_path / "R")
    done = _two_processes(tmp_path, ["run_dir=R"])
    lock.release()
    for p in done:
        assert p.returncode == 2 and len(_errors(p.stderr)) == 1, p.stderr
        assert "run_dir='R' is in use by another command" in _errors(p.stderr)[0]
    done = _two_processes(tmp_path, [])  # no run_dir: process 0 names it, process 1 follows
    assert [p.returncode for p in done] == [0, 0], done[0].stderr + done[1].stderr
    runs = list((tmp_path / "runs").iterdir())
    assert len(runs) == 1 and _rows(runs[0] / "metrics.csv") == [1]  # 64 steps: one iteration of 8 envs x 8


def _exchange(monkeypatch, outcomes: list[tuple[object, str]]) -> list[str]:
    """``agree_across_processes`` on each simulated process of ``outcomes`` [(config, error)] through one all-gather:
    a first pass collects every process's row, the second gives them all the stacked rows. Returns each one's error."""
    import jax
    import numpy as np
    from jax.experimental import multihost_utils

    monkeypatch.setattr(jax, "process_count", lambda: len(outcomes))
    rows = []
    for stacked in (False, True):
        if stacked:
            everyone = np.stack(rows)
            monkeypatch.setattr(multihost_utils, "process_allgather", lambda row: everyone)
        else:
            monkeypatch.setattr(multihost_utils, "process_allgather", lambda row: rows.append(row) or row[None])
        results = []
        for index, (config, error) in enumerate(outcomes):
            monkeypatch.setattr(jax, "process_index", lambda index=index: index)
            results.append(
                multihost.agree_across_processes(config if stacked else config.copy_and_resolve_references(), error)
            )
    return results


def test_every_process_takes_process_0s_run_dir_and_resume_and_the_first_error(monkeypatch):
    """The exchange, two processes simulated: process 1 named its own run dir (a later second's stamp) and kept
    resume=true where process 0's claim restarted the run from step 0; a refusal on process 1 is everyone's."""
    first, second = cfg_lib.default_config("cpu"), cfg_lib.default_config("cpu")
    first.run_dir, first.resume, second.run_dir, second.resume = "runs/a", False, "runs/b", True
    assert _exchange(monkeypatch, [(first, ""), (second, "")]) == ["", ""]
    assert (second.run_dir, second.resume) == ("runs/a", False)
    refused = "num_envs=9 is not divisible by the device count 2"
    both = [(cfg_lib.default_config("cpu"), ""), (cfg_lib.default_config("cpu"), refused)]
    assert _exchange(monkeypatch, both) == [f"process 1: {refused}"] * 2


def test_ctrl_c_in_start_up_is_one_line_and_exit_130(workdir, capsys, monkeypatch):
    import ppo.trainer

    def interrupted(*a, **k):
        raise KeyboardInterrupt

    monkeypatch.setattr(ppo.trainer, "make_train", interrupted)
    assert train_cli.main(COMMON + ["run_dir=R"]) == 130
    assert _err_lines(capsys) == ["interrupted: stopped (checkpoints written before are kept)"]


@pytest.mark.slow
def test_resume_keeps_or_refuses_the_log_and_ignores_temp_folders(workdir, capsys):
    assert train_cli.main(args(run_dir="R", total_steps=64)) == 0
    csv_path = workdir / "R" / "metrics.csv"
    csv_path.write_bytes(b"\x00\xff\xfe binary \x00" * 10)  # not a CSV: refused, left as it is
    capsys.readouterr()
    assert train_cli.main(["resume=R", "total_steps=128"]) == 2
    err = _err_lines(capsys)
    assert len([e for e in err if e.startswith("error: ")]) == 1 and "metrics.csv is not a training log" in err[-1], err
    assert csv_path.read_bytes() == b"\x00\xff\xfe binary \x00" * 10
    csv_path.write_bytes(b"")  # empty: nothing to lose, a new log starts
    tmp = workdir / "R" / "checkpoints" / "7.orbax-checkpoint-tmp-1234"  # a save cut short (disk full, kill -9)
    tmp.mkdir()
    assert train_cli.main(["resume=R", "total_steps=128"]) == 0
    assert "resumed from iteration 1" in capsys.readouterr().err  # not from the temp folder's "step 7"
    assert not tmp.exists()
    assert _rows(csv_path) == [2]


def test_tensorboard_is_cut_back_with_the_csv_on_resume(tmp_path):
    from ppo.logger import MetricsLogger

    logger = MetricsLogger(tmp_path, resume_iteration=3, resume_env_steps=192)
    assert logger._writer.purge_step == 193  # events after the checkpoint's step are dropped by TensorBoard
    logger.close()


def test_a_metric_the_header_lacks_widens_the_csv_and_keeps_its_rows(tmp_path):
    """An old run's CSV resumed by code that logs more, or a metric first seen after the first row (env/* columns
    come with the first finished episode): the header grows, every row stays."""
    from ppo.logger import MetricsLogger

    (tmp_path / "metrics.csv").write_text("iteration,env_steps,loss\n1,64,0.5\n2,128,0.4\n3,192,0.3\n")
    logger = MetricsLogger(tmp_path, resume_iteration=2, resume_env_steps=128)
    logger.write({"iteration": 3, "env_steps": 192, "loss": 0.2, "explained_variance": 0.7})
    logger.write({"iteration": 4, "env_steps": 256, "loss": 0.1, "explained_variance": 0.8, "env/fell": 0.01})
    logger.close()
    rows = list(csv.DictReader((tmp_path / "metrics.csv").open()))
    assert list(rows[0]) == ["iteration", "env_steps", "loss", "explained_variance", "env/fell"]
    assert [(r["iteration"], r["loss"], r["explained_variance"], r["env/fell"]) for r in rows] == [
        ("1", "0.5", "", ""),
        ("2", "0.4", "", ""),
        ("3", "0.2", "0.7", ""),
        ("4", "0.1", "0.8", "0.01"),
    ]


@pytest.mark.slow
def test_a_full_disk_is_one_line_and_keeps_the_checkpoints(workdir, capsys, monkeypatch):
    assert train_cli.main(args(run_dir="R", total_steps=64)) == 0

    def full(self, *a, **k):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(ckpt_lib.Checkpointer, "save", full)
    capsys.readouterr()
    assert train_cli.main(["resume=R", "total_steps=128"]) == 1
    err = _err_lines(capsys)
    assert err[-1].startswith("error: no space left on device in run_dir='R'") and "MiB free" in err[-1], err
    assert not any("Traceback" in ln for ln in err)
    assert [p.name for p in (workdir / "R" / "checkpoints").iterdir() if p.name.isdigit()] == ["1"]


@pytest.mark.slow
def test_evaluate_passes_over_a_damaged_latest_checkpoint(workdir, capsys):
    assert train_cli.main(COMMON + ["run_dir=R"]) == 0
    damaged = max(
        (p for p in (workdir / "R" / "checkpoints" / "2" / "policy").rglob("*") if p.is_file()),
        key=lambda p: p.stat().st_size,
    )
    damaged.write_bytes(b"")
    capsys.readouterr()
    assert evaluate_cli.main(["path=R", "episodes=4", "eval_envs=4", "max_seconds=0.2", "progress=false"]) == 0
    captured = capsys.readouterr()
    warnings = [ln for ln in captured.err.splitlines() if ln.startswith("WARNING: checkpoint step 2")]
    assert len(warnings) == 1 and "using step 1" in warnings[0]
    assert json.loads(captured.out.strip().splitlines()[-1])["iteration"] == 1


@pytest.mark.slow
def test_corrupt_files_name_themselves(workdir, capsys):
    assert train_cli.main(args(run_dir="R", total_steps=64)) == 0
    (workdir / "R" / "config.json").write_text("{garbage")
    for meta in (workdir / "R" / "checkpoints").glob("*/meta/metadata"):  # no copy to fall back on either
        meta.write_text("{garbage")
    capsys.readouterr()
    assert train_cli.main(["resume=R"]) == 2
    err = _err_lines(capsys)
    assert len(err) == 1 and "R/config.json cannot be read as JSON" in err[0], err
    assert compare_runs.main(["runs=R", "out=c.png"]) == 2
    assert "config.json cannot be read as JSON" in _err_lines(capsys)[0]
    (workdir / "R" / "config.json").write_text("{}")
    (workdir / "R" / "metrics.csv").write_bytes(b"\xff\xfe\x00\x01" * 50)
    assert compare_runs.main(["runs=R", "out=c.png"]) == 2
    assert "metrics.csv cannot be read as a training log" in _err_lines(capsys)[0]
    assert compare_runs.main(["runs=R", "out=/proc/c.png"]) == 2  # refused before any work
    assert "out='/proc/c.png' cannot be written" in _err_lines(capsys)[0]
    assert not (workdir / "c.png").exists()


def test_a_key_given_twice_is_named(capsys):
    assert cfg_lib.split_args(["seed=1", "seed=2", "seed=2"]) == [("seed", "1"), ("seed", "2"), ("seed", "2")]
    assert _err_lines(capsys) == ["note: seed is given twice (seed='1', then seed='2'); the last one counts"]


@pytest.mark.parametrize(
    "argv, needle",
    [
        (["lerning_rate=1e-3"], "unknown key 'lerning_rate'; did you mean learning_rate"),
        (["zzz=1"], "unknown key 'zzz'; run with --help for the keys"),
        ([f"seed={2**40}"], "seed=1099511627776 is out of range; allowed: an int in [0, 2147483647]"),
        (["lr_schedule=cosine"], "lr_schedule='cosine' is unknown; allowed: one of linear, adaptive"),
        (["init_std_params=-1"], "init_std_params=-1.0 is out of range; allowed: a float >= 0 (0: init_std)"),
    ],
)
def test_one_line_refusals(workdir, capsys, argv, needle):
    assert train_cli.main(["scenario=toy", "run_dir=R", *argv]) == 2
    err = _err_lines(capsys)
    assert len(err) == 1 and needle in err[0], err
    assert not (workdir / "R").exists()


@pytest.mark.slow
def test_checks_come_before_the_work(workdir, capsys):
    """Refused in one line before anything runs: a toy model on a robot scenario, push schedules that cannot run,
    noise levels beyond the paper's 40 %, a push after the episode, frames the renderer cannot make, an output file
    that cannot be written, a num_envs that cannot fit in memory."""
    from experiments import render
    from experiments.bench import physics
    from experiments.paper import behaviour, noise

    assert train_cli.main(args(run_dir="R", total_steps=64)) == 0
    capsys.readouterr()
    cases = [
        (
            evaluate_cli.main,
            ["path=R", "scenario=l1"],
            "was trained on 'toy' (6 observations, 4 actions); scenario='l1' has 38 and 35",
        ),
        (evaluate_cli.main, ["path=baseline", "env.push.interval=0,3"], "push.interval=(0, 3) is out of range"),
        (render.main, ["path=R", "out=V/v.mp4"], "was trained on 'toy', which has nothing to render"),
        (render.main, ["path=baseline", "out=/proc/x/v.mp4"], "out='/proc/x/v.mp4' cannot be written"),
        (noise.main, ["paths=baseline", "levels=0,50", "out=N"], "levels='0,50' has 50, which is out of range"),
        (behaviour.main, ["push_time=6", "seconds=5", "out=B"], "push_time=6 is not before seconds=5"),
        (behaviour.main, ["fps=500", "out=B"], "fps=500 is out of range; allowed: an int in [1, 200]"),
        (behaviour.main, ["width=4000", "out=B"], "width=4000 is out of range; allowed: an int in [1, 1280]"),
        (physics.main, ["json=/proc/x.json", "steps=1"], "json='/proc/x.json' cannot be written"),
        (physics.main, ["json=.", "steps=1"], "json='.' is a folder; allowed: a file"),
        (train_cli.main, ["scenario=toy", "num_envs=2000000000", "run_dir=M"], "is out of range; allowed: at most"),
        (
            train_cli.main,
            ["scenario=toy", "num_envs=400000000", "unroll_length=1", "num_minibatches=1", "run_dir=M"],
            "GiB available; allowed: num_envs up to about",
        ),
    ]
    for main, argv, needle in cases:
        assert main(argv) == 2, argv
        err = _err_lines(capsys)
        assert len(err) == 1 and needle in err[0], (argv, err)
    assert not any((workdir / d).exists() for d in ("N", "B", "M", "V"))


@pytest.mark.slow
def test_a_restart_in_place_moves_only_the_runs_own_files(workdir, capsys):
    """Other files in a run dir are never moved: without a config.json nothing is, with one only the run's files."""
    (workdir / "R").mkdir()
    (workdir / "R" / "notes.txt").write_text("mine")
    assert train_cli.main(args(run_dir="R", total_steps=64)) == 0
    assert (workdir / "R" / "notes.txt").read_text() == "mine"
    (workdir / "D" / "checkpoints").mkdir(parents=True)
    (workdir / "D" / "config.json").write_text("{}")
    (workdir / "D" / "notes.txt").write_text("mine")
    assert train_cli.main(args(run_dir="D", total_steps=64)) == 0
    assert (workdir / "D" / "notes.txt").read_text() == "mine"
    assert (next((workdir / "D").glob("abandoned_*")) / "config.json").read_text() == "{}"
    (workdir / "X" / "damaged_checkpoints" / "2").mkdir(parents=True)  # every step was damaged: no silent restart
    (workdir / "X" / "config.json").write_text("{}")
    capsys.readouterr()
    assert train_cli.main(args(run_dir="X", total_steps=64)) == 2
    assert "has no checkpoint that can be restored (see its damaged_checkpoints/)" in _err_lines(capsys)[0]


def test_a_last_row_cut_short_is_dropped_with_a_note_and_an_empty_log_is_named(tmp_path, capsys):
    """A crash while the last row was written leaves it cut (no line end, empty cells): the resume drops it and
    says so; an empty CSV says its rows are lost."""
    from ppo.logger import MetricsLogger

    path = tmp_path / "metrics.csv"
    full = "iteration,env_steps,loss,entropy\n1,64,0.5,1.0\n2,128,0.4,0.9\n"
    path.write_text(full + "3,192,0.")  # cut inside row 3, which the checkpoint (iteration 3) counts as written
    MetricsLogger(tmp_path, resume_iteration=3, resume_env_steps=192).close()
    assert [r["iteration"] for r in csv.DictReader(path.open())] == ["1", "2"]
    err = [ln for ln in capsys.readouterr().err.splitlines() if ln.strip()]
    assert len(err) == 1 and "dropped the last row" in err[0] and "'3'" in err[0], err
    path.write_text(full)  # a whole file: nothing dropped, no note
    MetricsLogger(tmp_path, resume_iteration=3, resume_env_steps=192).close()
    assert [r["iteration"] for r in csv.DictReader(path.open())] == ["1", "2"] and capsys.readouterr().err == ""
    path.write_text("")
    MetricsLogger(tmp_path, resume_iteration=3, resume_env_steps=192).close()
    err = [ln for ln in capsys.readouterr().err.splitlines() if ln.strip()]
    assert len(err) == 1 and "is empty; the rows before the resume are lost" in err[0], err


_TRAIN = ["experiments.train", "scenario=toy", "total_steps=4096", "progress=false"]
_EVALUATE = ["experiments.evaluate", "path=baseline", "episodes=2", "max_seconds=1", "progress=false"]


@pytest.mark.parametrize(
    "argv, signum, delay",
    [
        (argv, signum, delay)
        for argv in (_TRAIN, _EVALUATE)
        for signum, delay in (
            (signal.SIGINT, 0.5),
            (signal.SIGINT, 1.5),
            (signal.SIGINT, 0.5),
            (signal.SIGINT, 1.5),
            (signal.SIGTERM, 0.5),
            (signal.SIGTERM, 1.5),
        )
    ],
)
def test_a_signal_in_the_first_seconds_stops_the_command_in_one_line(tmp_path, argv, signum, delay):
    """Before a command's own handler is in place (imports, start-up), Ctrl-C / SIGTERM still end it: one line,
    exit 130 / 143, never a swallowed KeyboardInterrupt and a run that goes on to exit 0."""
    extra = [f"run_dir={tmp_path / 'R'}"] if argv[0] == "experiments.train" else []
    proc = subprocess.Popen(
        [sys.executable, "-m", *argv, *extra],
        cwd=REPO,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,  # as a shell's job: the signal reaches the command alone
    )
    time.sleep(delay)
    proc.send_signal(signum)
    _, err = proc.communicate(timeout=120)
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert proc.returncode == 128 + signum and lines and lines[0].startswith("interrupted"), err
    # The command's own output is that one line. A process it did not start can share the pipe: on CI, a helper run
    # as ``python -c`` printed a BrokenPipeError (``File "<string>"``) after the command had exited. No line after
    # the first comes from the command: no KeyboardInterrupt, no frame of this project's code.
    foreign = lines[1:]
    assert not any("KeyboardInterrupt" in ln or str(REPO) in ln or "experiments" in ln for ln in foreign), err
    assert not foreign or (foreign[0].startswith("Traceback") and 'File "<string>"' in err), err


@pytest.mark.slow
def test_a_broken_config_json_is_replaced_by_the_checkpoints_copy_on_resume(workdir, capsys):
    assert train_cli.main(args(run_dir="R", total_steps=128, stop_after_steps=64)) == 0
    (workdir / "R" / "config.json").write_text("{broken")
    capsys.readouterr()
    assert train_cli.main(["resume=R"]) == 0
    notes = [ln for ln in _err_lines(capsys) if ln.startswith("note:")]
    assert len(notes) == 1 and "config.json cannot be read as JSON" in notes[0] and "/meta (step 1)" in notes[0]
    assert json.loads((workdir / "R" / "config.json").read_text())["total_steps"] == 128  # written again
    assert _rows(workdir / "R" / "metrics.csv") == [1, 2]


@pytest.fixture
def tiny_disk(tmp_path):
    """A 3-MiB tmpfs (root and a kernel that lets it mount; skipped otherwise), unmounted after the test."""
    mount = tmp_path / "disk"
    mount.mkdir()
    proc = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=3m", "tmpfs", str(mount)], capture_output=True)
    if proc.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here: {proc.stderr.decode().strip()[:80]}")
    yield mount
    subprocess.run(["umount", str(mount)], capture_output=True)


@pytest.mark.slow
@pytest.mark.parametrize("fill_kib", [2200, 2900])  # the disk fills in the first checkpoint / in a later one
def test_a_real_full_disk_is_one_line_and_exit_1(tiny_disk, fill_kib):
    (tiny_disk / "fill").write_bytes(b"\0" * fill_kib * 1024)
    argv = [sys.executable, "-m", "experiments.train", "scenario=toy", "total_steps=16384", "progress=false"]
    proc = subprocess.run(argv + [f"run_dir={tiny_disk / 'r'}"], cwd=REPO, capture_output=True, text=True, timeout=300)
    lines = [ln for ln in proc.stderr.splitlines() if ln.strip() and not ln.startswith("{")]
    errors = [ln for ln in lines if ln.startswith("error: ")]
    assert proc.returncode == 1 and len(errors) == 1 and "no space left on device" in errors[0], proc.stderr[-2000:]
    assert "Traceback" not in proc.stderr and len(lines) <= 4, lines  # the run's own lines and the error, no more


def test_render_names_a_missing_folder_before_it_makes_it(tmp_path, capsys):
    from experiments import render

    out = tmp_path / "new" / "folder" / "v.mp4"
    pairs = [("path", "baseline"), ("out", str(out))]
    _, scenario, path = render.prepare(cfg_lib.apply_overrides(render.defaults(), pairs))
    assert scenario == "l1" and path == out
    err = _err_lines(capsys)
    assert len(err) == 1 and err[0].startswith("note: the folder") and "is created for the video" in err[0], err
    assert not (tmp_path / "new").exists()  # the check writes nothing
