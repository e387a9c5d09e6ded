"""``experiments/bench/gpu.sh evaluate`` on the toy on CPU: an evaluation paused into the call's output folder and
resumed by the next call from the file it returned ends with the summary of one uninterrupted evaluation."""

from __future__ import annotations

import json
import os
import subprocess
from pathlib import Path

import pytest

from experiments import evaluate as evaluate_cli

REPO = Path(__file__).resolve().parents[2]


def _gpu_sh(out: Path, part: str, env: dict[str, str], timeout: float = 300) -> subprocess.CompletedProcess:
    """``bash experiments/bench/gpu.sh OUT PART`` from the repository root with ``env`` on top of this one's."""
    return subprocess.run(
        ["bash", "experiments/bench/gpu.sh", str(out), part],
        cwd=REPO,
        env={**os.environ, **env},
        capture_output=True,
        text=True,
        timeout=timeout,
    )


def _call(out: Path, policy: Path, **env) -> str:
    base = {
        "EVAL_PATHS": f"{policy},{policy}",
        "EVAL_EPISODES": "4",
        "EVAL_MAX_S": "1",
        "EVAL_SEED": "7",
        "EVAL_ARGS": "chunk_seconds=0.5",
        "EVAL_PAUSE_S": "1e-6",  # every call pauses after its first chunk
    }
    proc = _gpu_sh(out, "evaluate", {**base, **env})
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
    return (out / "evaluate.log").read_text()


@pytest.mark.slow
def test_an_evaluation_goes_on_from_the_state_file_a_call_returned(toy_policy, tmp_path, capsys):
    args = [f"path={toy_policy},{toy_policy}", "episodes=4", "eval_envs=4", "max_seconds=1", "seed=7"]
    assert evaluate_cli.main([*args, "chunk_seconds=0.5", "progress=false"]) == 0
    whole = [json.loads(ln) for ln in capsys.readouterr().out.splitlines() if ln.startswith("{")]

    state, calls = "", 0
    while True:
        out = tmp_path / f"call{calls}"
        log = _call(out, toy_policy, **({"EVAL_STATE": state} if state else {}))
        calls += 1
        if "evaluate rc=75" not in log:
            break
        state = str(out / "eval_state.npz")
        assert Path(state).is_file() and not (out / "evaluate.jsonl").exists()
        assert calls < 10
    assert "evaluate rc=0" in log and calls >= 2 and not (out / "eval_state.npz").exists()
    got = [json.loads(ln) for ln in (out / "evaluate.jsonl").read_text().splitlines()]
    assert got == whole


def test_a_state_file_that_is_not_there_is_not_taken_for_a_fresh_start(tmp_path):
    log = _call(tmp_path / "out", tmp_path / "no_policy", EVAL_STATE=str(tmp_path / "missing.npz"))
    assert "cannot read the state to resume" in log and "evaluate rc=" not in log


@pytest.mark.slow
def test_evaluations_side_by_side_resume_each_from_the_folder_a_call_returned(toy_policy, tmp_path, capsys):
    """``gpu.sh evaluations``: two evaluations in one call, each in its own process and folder, paused and resumed by
    the next call (``RESUME``) to the summaries of uninterrupted ones; a call after both ended plays neither again."""
    args = ["episodes=4", "eval_envs=4", "max_seconds=1", "chunk_seconds=0.5", "progress=false"]
    whole = {}
    for name, extra in (
        ("two", [f"path={toy_policy},{toy_policy}", "seed=7"]),
        ("one", [f"path={toy_policy}", "seed=3"]),
    ):
        assert evaluate_cli.main([*args, *extra]) == 0
        whole[name] = [json.loads(ln) for ln in capsys.readouterr().out.splitlines() if ln.startswith("{")]
    evals = f"two=path={toy_policy},{toy_policy} seed=7;one=command=experiments.evaluate path={toy_policy} seed=3"
    env = {"EVALS": evals, "EVAL_EPISODES": "4", "EVAL_MAX_S": "1", "EVAL_ARGS": "chunk_seconds=0.5"}
    env["EVAL_PAUSE_S"] = "1e-6"  # each pauses after its first chunk: 2 chunks of 0.5 s, so two calls end them

    def call(out: Path, **more) -> str:
        proc = _gpu_sh(out, "evaluations", {**env, **more})
        assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
        return proc.stdout

    first = call(tmp_path / "call0")
    assert all(f"evaluation {name}: evaluate rc=75" in first for name in whole), first
    for name in whole:
        assert (tmp_path / "call0" / name / "eval_state.npz").is_file()
    second = call(tmp_path / "call1", RESUME=str(tmp_path / "call0"))
    assert second.count("(resumes ") == 2, second
    assert all(f"evaluation {name}: evaluate rc=0" in second for name in whole), second
    for name, lines in whole.items():
        got = [json.loads(ln) for ln in (tmp_path / "call1" / name / "evaluate.jsonl").read_text().splitlines()]
        assert got == lines
    # a call after both ended plays neither, and returns their folders as they were, so that the next one does not
    # play them either
    for prev, now in (("call1", "call2"), ("call2", "call3")):
        again = call(tmp_path / now, RESUME=str(tmp_path / prev))
        assert again.count("not played again") == 2 and "evaluate rc=" not in again, again
        for name, lines in whole.items():
            got = [json.loads(ln) for ln in (tmp_path / now / name / "evaluate.jsonl").read_text().splitlines()]
            assert got == lines
    bad = _gpu_sh(tmp_path / "bad", "evaluations", {**env, "EVALS": f"a=path={toy_policy};a=path={toy_policy}"}, 60)
    assert bad.returncode == 2 and "bad entry 'a=path=" in bad.stdout and not (tmp_path / "bad" / "a").exists()
    # a command other than the evaluating ones plays nothing, and says so in its folder's log
    other = call(tmp_path / "other", EVALS=f"x=command=os path={toy_policy}")
    log = (tmp_path / "other" / "x" / "evaluate.log").read_text()
    assert "command=os is not one of experiments.evaluate" in log and "evaluate rc=" not in log, other
