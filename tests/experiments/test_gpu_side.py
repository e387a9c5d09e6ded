"""``experiments/bench/gpu.sh side`` on the toy on CPU: arms side by side, one archive per arm, every seed evaluated,
a failed arm skipped, and a later call continuing the arms from their archives (a .tgz, or one unpacked as under
results/)."""

from __future__ import annotations

import json
import os
import subprocess
import tarfile
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
ARM = "num_envs=8 unroll_length=8 num_minibatches=2 num_epochs=2 episode_length=10 total_steps=512 checkpoint_every=2"


def _side(out: Path, **env) -> str:
    base = {"SIDE_SCENARIO": "toy", "SIDE_S": "200", "EVAL_EPISODES": "8", "EVAL_MAX_S": "1", "CALL_S": "500"}
    proc = subprocess.run(
        ["bash", "experiments/bench/gpu.sh", str(out), "side"],
        cwd=REPO,
        env={**os.environ, **base, **env},
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
    return (out / "side.txt").read_text()


def _evals(summary: str) -> dict[str, dict]:
    rows = [json.loads(ln[len("eval ") :]) for ln in summary.splitlines() if ln.startswith("eval {")]
    return {f"{Path(r['path'].split('@')[0]).name}@{r['seed_index']}": r for r in rows}


@pytest.mark.slow
def test_arms_side_by_side_then_resumed_from_their_archives(tmp_path):
    first = tmp_path / "first"
    summary = _side(
        first,
        ARMS=f"a={ARM};bad=num_minibatches=3 num_envs=8;b={ARM} num_minibatches=4",
        SIDE_STEPS="256",
    )
    assert summary.count("memory share 0.3") == 3  # CARD_SHARE unset: 0.9 of the card over the three arms
    assert {p.name for p in first.glob("arm_*.tgz")} >= {"arm_a.tgz", "arm_b.tgz"}
    with tarfile.open(first / "arm_a.tgz") as tar:
        names = tar.getnames()
    assert "a/checkpoints/4/train_state" in names and "a/checkpoints/4/env_state.dropped" in names
    assert not any("/env_state/" in n for n in names)  # left out: the archive stays small
    assert "a/checkpoints/4/env_clock" in names  # kept: the resume carries the episode ages on (no reset wave)
    # an older checkpoint keeps its policy (a learning curve's point) but not its training state
    assert "a/checkpoints/2/policy" in names and not any(n.startswith("a/checkpoints/2/train_state") for n in names)
    evals = _evals(summary)
    assert set(evals) == {"a@0", "a@1", "b@0", "b@1"}  # the failed arm is skipped, every seed of the others counted
    assert all(r["iteration"] == 4 and r["episodes"] == 8 for r in evals.values())
    assert "arm bad rc=2" in summary  # refused in one line, not archived as a run, not evaluated

    # b resumes from its archive unpacked as under results/ (<name>/, its log in <name>/train.log), a from its .tgz
    with tarfile.open(first / "arm_b.tgz") as tar:
        if hasattr(tarfile, "data_filter"):  # the safe "data" filter, from Python 3.11.4 on
            tar.extractall(first, filter="data")
        else:  # an older 3.11: our own archive, extracted plainly
            tar.extractall(first)
    (first / "arm_b.tgz").unlink()
    (first / "b.log").rename(first / "b" / "train.log")
    second = tmp_path / "second"
    # b goes on past its budget: an entry's keys apply on top of the resumed config (total_steps may change)
    summary = _side(second, ARMS="a;b=total_steps=768;gone", RESUME=str(first))
    assert "arm gone: neither" in summary and "skipped" in summary  # no archive to resume: not started afresh
    evals = _evals(summary)
    assert set(evals) == {"a@0", "a@1", "b@0", "b@1"}
    assert [evals[k]["iteration"] for k in ("a@0", "a@1", "b@0", "b@1")] == [8, 8, 12, 12]
    with tarfile.open(second / "arm_a.tgz") as tar:
        log = tar.extractfile("a.log").read().decode()
    assert "resumed from iteration 4" in log and "fresh episodes" in log
    with tarfile.open(second / "arm_b.tgz") as tar:
        names = tar.getnames()
        log = tar.extractfile("b.log").read().decode()
    assert "resumed from iteration 4" in log and "b/checkpoints/12/train_state" in names
    assert any(n.startswith("b.log.") for n in names) and "b/train.log" not in names  # the first log kept beside


@pytest.mark.slow
def test_card_share_divides_the_memory_between_the_arms_and_a_bad_one_is_refused(tmp_path):
    """CARD_SHARE=0.5 with two arms gives each process 0.25 of the card (the share each arm's line reports, the value
    its process gets as XLA_PYTHON_CLIENT_MEM_FRACTION); a share outside (0, 1] is refused in one line with exit code 2
    before anything is written."""
    out = tmp_path / "out"
    summary = _side(out, ARMS="x=num_minibatches=3 num_envs=8;y=num_minibatches=3 num_envs=8", CARD_SHARE="0.5")
    assert summary.count("memory share 0.25") == 2, summary
    assert "arm x rc=2" in summary and "arm y rc=2" in summary  # refused by the trainer (8 envs in 3 minibatches)
    for bad in ("1.5", "0", "half"):
        proc = subprocess.run(
            ["bash", "experiments/bench/gpu.sh", str(tmp_path / bad), "side"],
            cwd=REPO,
            env={**os.environ, "CARD_SHARE": bad, "ARMS": "x="},
            capture_output=True,
            text=True,
            timeout=60,
        )
        assert proc.returncode == 2 and f"CARD_SHARE={bad}:" in proc.stderr and "(0, 1]" in proc.stderr
        assert len(proc.stderr.strip().splitlines()) == 1 and not (tmp_path / bad).exists()
