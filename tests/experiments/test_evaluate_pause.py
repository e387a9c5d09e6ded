"""``experiments.evaluate state=<file> stop_after_seconds=<s>``: an evaluation over several calls of limited time
(exit code 75 while paused) ends with the summary of one uninterrupted call; bad combinations are refused in one
line."""

import json
import re

import numpy as np
import pytest

from experiments import evaluate as evaluate_cli


def _common(policy) -> list[str]:
    # 2 rounds of 4 episodes of up to 1 s in chunks of 0.25 s: pauses within and between rounds
    return [f"path={policy}", "episodes=6", "eval_envs=4", "max_seconds=1", "chunk_seconds=0.25", "progress=false"]


def test_a_paused_evaluation_resumes_to_the_summary_of_one_call(toy_policy, tmp_path, capsys):
    assert evaluate_cli.main(_common(toy_policy)) == 0
    whole = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    state = tmp_path / "paused" / "toy.npz"
    paused = [f"state={state}", "stop_after_seconds=1e-6"]  # every call pauses after its first chunk
    calls, code = 0, 75
    while code == 75 and calls < 20:
        code, calls = evaluate_cli.main(_common(toy_policy) + paused), calls + 1
        captured = capsys.readouterr()
        if code == 75:
            assert state.is_file() and captured.out == ""
            *_, line, so_far = captured.err.strip().splitlines()
            assert line.endswith("run the same command again to go on"), captured.err
            # what the pause says already: the policy (named by its path) has episodes begun, some maybe running
            name = re.escape(str(toy_policy))
            pattern = rf"so far: {name}: \d running, ([46]) of 6 begun, mean (so far|>=) \S+ sim s"
            got = re.fullmatch(pattern, so_far)
            assert got and (got[1] == "6") == (got[2] == ">="), so_far  # a bound once all 6 have begun
    assert code == 0 and calls >= 3 and not state.exists()
    assert json.loads(captured.out.strip().splitlines()[-1]) == whole


def test_pausing_refuses_a_missing_state_and_another_evaluations_state(toy_policy, tmp_path, capsys):
    assert evaluate_cli.main(_common(toy_policy) + ["stop_after_seconds=5"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "stop_after_seconds=5 needs state=<file>" in err[0]
    state = tmp_path / "toy.npz"
    assert evaluate_cli.main(_common(toy_policy) + [f"state={state}", "stop_after_seconds=1e-6"]) == 75
    capsys.readouterr()
    assert evaluate_cli.main(_common(toy_policy) + [f"state={state}", "seed=9"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "paused with seed=0, not 9" in err[0] and state.is_file()  # kept for its own command
    assert evaluate_cli.main(_common(toy_policy) + [f"state={state}", "stochastic=true"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "paused with stochastic=False, not True" in err[0] and state.is_file()


def test_the_kept_physics_fields_are_mujocos_own_integration_state():
    """``PHYSICS_INPUTS`` is MuJoCo's mjSTATE_INTEGRATION as MJX names it (what mj_step reads), so a MuJoCo that adds
    a state field fails here instead of the field being dropped from paused evaluations as a derived one."""
    from mujoco.mjx._src import io as mjx_io

    from ppo import evaluation

    assert set(evaluation.PHYSICS_INPUTS) == set(mjx_io._STATE_MAP.values())


@pytest.mark.slow
def test_a_paused_l1_evaluation_keeps_only_the_physics_inputs_and_resumes_exactly(l1_policy, tmp_path, capsys):
    """On the robot the pause writes MJX's inputs alone (``ppo.evaluation.PHYSICS_INPUTS``; the derived fields come
    from a fresh round's state), and the resumed episodes still end as one uninterrupted call's do. The sizes are
    those of the play test's evaluation (one env, 3 s), so the two share one compiled player."""
    args = [f"path={l1_policy}", "seed=3", "episodes=1", "eval_envs=1", "max_seconds=3", "progress=false"]
    assert evaluate_cli.main(args) == 0
    whole = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    state = tmp_path / "l1.npz"
    code, calls, sizes = 75, 0, []
    while code == 75 and calls < 10:
        code, calls = evaluate_cli.main([*args, f"state={state}", "stop_after_seconds=1e-6"]), calls + 1
        captured = capsys.readouterr()
        if code == 75:
            with np.load(state) as saved:
                kept = json.loads(str(saved["state"]))["kept"]
                sizes.append(sum(saved[f"carry_{i}"].nbytes for i in kept))
    assert code == 0 and calls >= 2 and not state.exists(), captured.err
    assert json.loads(captured.out.strip().splitlines()[-1]) == whole
    assert 0 < max(sizes) < 16_000  # bytes for one env: the full physics state alone is about 38 kB


def test_a_later_program_starts_only_with_room_for_its_start(monkeypatch, capsys):
    """``room_for_a_program``: with ``state`` and ``stop_after_seconds``, a command of several programs starts the
    next one only while ``PROGRAM_START_S`` is left (else exit 75, its line on stderr); off without a limit or a
    state file."""
    import ml_collections

    args = lambda **kw: ml_collections.ConfigDict({"state": "s.npz", "stop_after_seconds": 0.0, **kw})
    now = evaluate_cli.time.monotonic()
    monkeypatch.setattr(evaluate_cli, "_STARTED", [now - 1000.0])  # the command began 1000 s ago
    assert evaluate_cli.room_for_a_program(args(stop_after_seconds=2000.0), "l2's program") is None
    assert capsys.readouterr().err == ""
    limit = 1000.0 + evaluate_cli.PROGRAM_START_S - 1.0  # 1 s short of room
    assert evaluate_cli.room_for_a_program(args(stop_after_seconds=limit), "l2's program") == evaluate_cli.PAUSED_EXIT
    err = capsys.readouterr().err.strip()
    assert err.startswith("paused before l2's program") and err.endswith("run the same command again to go on")
    assert evaluate_cli.room_for_a_program(args(), "x") is None  # no limit
    assert evaluate_cli.room_for_a_program(args(stop_after_seconds=limit, state=""), "x") is None  # no state file


def test_a_compacted_evaluation_gives_the_full_batchs_episodes_and_says_its_sizes(toy_policy, tmp_path, capsys):
    """``compact=true compact_min_envs=1``: the toy's episodes end at different steps, so the batch halves (8, 4, 1
    envs, one ``pace:`` line each) and the durations, NNI and mean-action MSI are the full batch's (the sampled MSI
    draws other noise); paused after every chunk, it resumes to the uninterrupted compacted summary."""
    common = [f"path={toy_policy}", "episodes=8", "eval_envs=8", "max_seconds=5", "chunk_seconds=0.25"]
    common += ["progress=false"]
    assert evaluate_cli.main(common) == 0
    whole = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert evaluate_cli.main([*common, "compact=true", "compact_min_envs=1"]) == 0
    captured = capsys.readouterr()
    compacted = json.loads(captured.out.strip().splitlines()[-1])
    sizes = [int(s) for s in re.findall(r"^pace: round 1/1, 1 x (\d+) envs", captured.err, re.MULTILINE)]
    assert sizes[0] == 8 and len(sizes) >= 2 and sizes == sorted(sizes, reverse=True), captured.err
    for key in ("mean_episode_length", "mean_return", "nni", "msi_deterministic", "truncated_fraction"):
        assert compacted[key] == whole[key], key
    assert evaluate_cli.main([*common, "compact=true"]) == 0  # the CPU's floor, 8: no smaller size here
    assert re.findall(r"^pace: .* x (\d+) envs", capsys.readouterr().err, re.MULTILINE) == ["8"]
    state, code = tmp_path / "compact.npz", 75
    for _ in range(40):
        code = evaluate_cli.main(
            [*common, "compact=true", "compact_min_envs=1", f"state={state}", "stop_after_seconds=1e-6"]
        )
        out = capsys.readouterr().out
        if code != 75:
            break
    assert code == 0 and json.loads(out.strip().splitlines()[-1]) == compacted
