"""Episode accounting of every evaluation path against hand-made episodes that end at known steps: an episode that
terminates at its k-th step lasts k steps (the kernel-alone baseline, ``experiments.evaluate`` and the periodic
evaluation during training all count it so); the cap, early stop and per-env info overrides of the chunked player."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from brax.envs.base import Env, State

from ppo import evaluation


class FallsAtK(Env):
    """Each env terminates at its k-th step, k = info['k'] (default 5 + the env's draw 0..7); reward 1 per step."""

    dt = 0.01

    @property
    def observation_size(self):
        return 1

    @property
    def action_size(self):
        return 2

    @property
    def backend(self):
        return "none"

    def reset(self, rng):
        k = 5 + jax.random.randint(rng, (), 0, 8)
        zero = jnp.zeros(())
        return State(
            pipeline_state=None,
            obs=jnp.zeros(1),
            reward=zero,
            done=zero,
            metrics={"one": zero},
            info={"t": jnp.zeros((), jnp.int32), "k": k},
        )

    def step(self, state, action):
        t = state.info["t"] + 1
        done = (t >= state.info["k"]).astype(jnp.float32)
        return state.replace(
            obs=state.obs + 1.0,
            reward=jnp.ones(()),
            done=done,
            metrics={"one": jnp.ones(())},
            info={**state.info, "t": t},
        )


def test_player_counts_the_terminating_step_and_stops_early():
    env = FallsAtK()
    player = evaluation.make_player(
        env, evaluation.zero_act(env), num_envs=4, chunk_steps=3, record=lambda s, a: {"obs": s.obs[:, 0]}
    )
    ks = jnp.asarray([1, 4, 7, 30], jnp.int32)
    out = evaluation.run_episodes(player, (), 4, max_steps=20, overrides=lambda r: {"k": ks})
    np.testing.assert_array_equal(out["length"], [1, 4, 7, 20])  # the last reaches the cap of 20
    np.testing.assert_array_equal(out["return"], [1, 4, 7, 20])
    np.testing.assert_array_equal(out["metric/one"], 1.0)  # per-step mean over the steps that counted
    assert out["records"]["obs"].shape == (21, 4)  # 7 chunks of 3: stopped once every episode had ended
    np.testing.assert_array_equal(out["records"]["obs"][:, 3], np.arange(21))
    # without overrides: k drawn at reset, rounds of 4 for 6 episodes
    out = evaluation.run_episodes(player, (), 6, max_steps=50, seed=1)
    assert out["length"].shape == (6,) and np.all((out["length"] >= 5) & (out["length"] <= 12))


def test_scan_evaluator_counts_like_the_player():
    env = FallsAtK()

    class Zero:  # a policy network whose mean is 0, so both drivers play the same zero actions
        @staticmethod
        def apply(params, obs):
            return jnp.zeros(obs.shape[:-1] + (2,)), jnp.zeros(obs.shape[:-1] + (2,))

    nets = type("Nets", (), {"policy": Zero})()
    evaluate = evaluation.make_evaluator(env, nets, episode_length=9, num_envs=4, obs_clip=5.0)
    from ppo import normalization

    out_scan = evaluation.evaluate_episodes(evaluate, {}, normalization.init(1), 8, 4, seed=2)
    player = evaluation.make_player(env, evaluation.zero_act(env), num_envs=4, chunk_steps=5)
    out_run = evaluation.run_episodes(player, (), 8, max_steps=9, seed=2)
    np.testing.assert_array_equal(out_scan["length"], out_run["length"])
    assert np.any(out_run["length"] == 9) and np.any(out_run["length"] < 9)


def test_a_paused_evaluation_resumes_to_the_episodes_of_one_call(tmp_path):
    """``state_file``: paused after every chunk (within a round and between rounds), each call resuming the last,
    the episodes end as in one uninterrupted call; the file goes once they are done; other arguments are refused."""
    env = FallsAtK()
    player = evaluation.make_player(env, evaluation.zero_act(env), num_envs=4, chunk_steps=2)
    whole = evaluation.run_episodes(player, (), 6, max_steps=20, seed=1)
    state, pauses, sums = tmp_path / "paused.npz", 0, []
    while pauses < 50:
        try:
            out = evaluation.run_episodes(player, (), 6, 20, seed=1, state_file=state, should_stop=lambda ahead: True)
            break
        except evaluation.EvaluationPaused as paused:
            pauses += 1
            assert paused.state_file == state and state.is_file()
            ((running, begun, mean),) = paused.so_far
            assert 0 <= running <= begun <= 6
            sums.append(mean * begun)
            if pauses == 1:  # 2 steps into the first round: its 4 episodes (of 5-12 steps) all running, 2 steps long
                assert (running, begun, mean) == (4, 4, pytest.approx(2 * env.dt))
                line = "so far: a: 4 running, 4 of 6 begun, mean so far 0.02 sim s"
                assert paused.so_far_line(["a"]) == line
            if begun == 6:  # every episode begun: the mean so far bounds the final one from below
                assert paused.so_far_line(["a"]).endswith(f"6 of 6 begun, mean >= {mean:.3g} sim s")
    assert pauses >= 4  # two rounds of episodes of 5-12 steps in chunks of 2
    # the total length so far only grows, and never passes the total the evaluation ends with
    assert sums == sorted(sums) and sums[-1] <= whole["length"].sum() * env.dt * (1 + 1e-6)
    assert set(out) == set(whole) and not state.exists()
    for key in whole:
        np.testing.assert_array_equal(out[key], whole[key])
    with pytest.raises(evaluation.EvaluationPaused):
        evaluation.run_episodes(player, (), 6, 20, seed=1, state_file=state, should_stop=lambda ahead: True)
    with pytest.raises(evaluation.PausedStateError, match="paused with seed=1, not 2"):
        evaluation.run_episodes(player, (), 6, 20, seed=2, state_file=state)
    recording = evaluation.make_player(env, evaluation.zero_act(env), 4, 2, record=lambda s, a: {"obs": s.obs[:, 0]})
    with pytest.raises(ValueError, match="state_file is for episodes without records"):
        evaluation.run_episodes(recording, (), 6, 20, state_file=tmp_path / "other.npz")


class FallsAtKOnce(FallsAtK):
    """FallsAtK ending at step k + the action's first entry: each stacked policy (a constant action) its own ends."""

    def step(self, state, action):
        nstate = super().step(state, action)
        done = (nstate.info["t"] >= state.info["k"] + action[0].astype(jnp.int32)).astype(jnp.float32)
        return nstate.replace(done=done)


def _shift_act(act_args, obs, key):
    """The stacked policy's act_args as its constant action; a metric drawn from the batch's key (as sampled actions
    are: each row's draw depends on its position in the batch)."""
    return jnp.full((obs.shape[0], 2), act_args, jnp.float32), {"noise": jax.random.normal(key, (obs.shape[0],))}


def test_a_compacted_round_plays_the_same_episodes_at_smaller_batches(tmp_path):
    """``compact``: once every policy has at most half its rows alive, the round goes on at a smaller batch (the
    halving ladder, one compile per size); every episode's length, return and step metrics are those of the full
    batch, for one policy and for two stacked ones whose episodes end at other steps. Paused after every chunk and
    resumed, a compacted evaluation gives exactly the uninterrupted compacted one, the noise drawn by batch position
    included, also where episodes end with no change of size (the rows in play are kept in the state file); the
    ladder stops at ``compact_min_envs``; records refuse it."""
    env = FallsAtK()
    ks = jnp.asarray([1, 2, 3, 3, 4, 5, 6, 8, 9, 12, 15, 21, 26, 33, 40, 60], jnp.int32)
    player = evaluation.make_player(env, evaluation.zero_act(env), num_envs=16, chunk_steps=2)
    args = dict(num_episodes=16, max_steps=50, overrides=lambda r: {"k": ks})
    whole = evaluation.run_episodes(player, (), **args)
    compacted = evaluation.run_episodes(player, (), **args, compact=True, compact_min_envs=1)
    assert player.resized is not None and player.resized.cache_info().currsize >= 3  # 8, 4, 2 (and 1) rows
    for key in whole:
        np.testing.assert_array_equal(compacted[key], whole[key])
    np.testing.assert_array_equal(whole["length"], np.minimum(ks, 50))
    floor = evaluation.make_player(env, evaluation.zero_act(env), num_envs=16, chunk_steps=2)
    evaluation.run_episodes(floor, (), **args, compact=True, compact_min_envs=8)
    assert floor.resized is not None and floor.resized.cache_info().currsize == 1  # 8 rows, no smaller
    # two stacked policies: the second's episodes last 10 steps longer; seven long ones among ended ones, so that
    # rows in play end while the size stays
    ks2 = jnp.asarray([1, 1, 40, 40, 40, 40, 40, 40, 40, 1, 1, 1, 1, 1, 1, 12], jnp.int32)
    args2 = {**args, "overrides": lambda r: {"k": ks2}}
    stacked = evaluation.make_player(FallsAtKOnce(), _shift_act, num_envs=16, chunk_steps=2, policies=2)
    two = jnp.asarray([0.0, 10.0])
    whole2 = evaluation.run_episodes(stacked, two, **args2)
    np.testing.assert_array_equal(whole2["length"], [np.minimum(ks2, 50), np.minimum(ks2 + 10, 50)])
    compacted2 = evaluation.run_episodes(stacked, two, **args2, compact=True, compact_min_envs=1)
    for key in ("length", "return", "metric/one"):
        np.testing.assert_array_equal(compacted2[key], whole2[key])
    # paused after every chunk, each call resuming (and compacting) where the last stopped
    state, calls = tmp_path / "compact.npz", 0
    while calls < 60:
        calls += 1
        try:
            out = evaluation.run_episodes(
                stacked, two, **args2, compact=True, compact_min_envs=1, state_file=state, should_stop=lambda s: True
            )
            break
        except evaluation.EvaluationPaused as paused:
            # what the pause says of each stacked policy, d steps in: its episodes longer than d still running, the
            # mean of min(length, d); the same while compacted (the rows out of play kept at the full size)
            d = round(paused.played_s / env.dt)
            expected = [
                (int((x > d).sum()), 16, pytest.approx(np.minimum(x, d).mean() * env.dt)) for x in whole2["length"]
            ]
            assert paused.so_far == expected, (d, paused.so_far)
    assert calls > 10 and not state.exists()
    for key in compacted2:
        np.testing.assert_array_equal(out[key], compacted2[key])
    recording = evaluation.make_player(env, evaluation.zero_act(env), 4, 2, record=lambda s, a: {"obs": s.obs[:, 0]})
    with pytest.raises(ValueError, match="compact is for episodes without records"):
        evaluation.run_episodes(recording, (), 4, 20, compact=True)


def _split(lines: list[str]) -> tuple[list[str], list[str]]:
    """(the ``compiled:`` lines, the others) of ``pace_log``'s stderr."""
    return [e for e in lines if e.startswith("compiled: ")], [e for e in lines if not e.startswith("compiled: ")]


def test_the_pace_log_gives_one_line_per_batch_size_with_contiguous_spans(tmp_path, capsys):
    """``pace_log``: one stderr line per stretch at one batch size (16, 8, 4, 2, 1 rows as the episodes end), the
    spans contiguous from 0 to the longest episode's last chunk, each with its chunk count; a pause ends a stretch and
    the resumed call starts the next where it stopped."""
    import re

    env = FallsAtK()
    ks = jnp.asarray([1, 2, 3, 3, 4, 5, 6, 8, 9, 12, 15, 21, 26, 33, 40, 60], jnp.int32)
    player = evaluation.make_player(env, evaluation.zero_act(env), num_envs=16, chunk_steps=2)
    args = dict(num_episodes=16, max_steps=50, overrides=lambda r: {"k": ks}, compact=True, compact_min_envs=1)

    def stretches() -> list[tuple[int, float, float, int]]:
        pattern = r"pace: round 1/1, 1 x (\d+) envs, ([\d.]+)-([\d.]+) sim s: (\d+) chunks? of 2 steps in"
        return [(int(e), float(a), float(b), int(c)) for e, a, b, c in re.findall(pattern, capsys.readouterr().err)]

    evaluation.run_episodes(player, (), **args)
    assert stretches() == []  # off by default
    evaluation.run_episodes(player, (), **args, pace_log=True)
    lines = stretches()
    assert [e for e, *_ in lines] == [16, 8, 4, 2, 1]
    assert lines[0][1] == 0 and lines[-1][2] == 50 * env.dt  # the last episode runs to the cap (min(60, 50))
    for (*_, end, _), (_, start, *_) in zip(lines, lines[1:]):
        assert end == start
    assert all(2 * c * env.dt == pytest.approx(b - a) for _, a, b, c in lines)
    state = tmp_path / "pace.npz"
    with pytest.raises(evaluation.EvaluationPaused):  # paused after the first chunk
        evaluation.run_episodes(player, (), **args, pace_log=True, state_file=state, should_stop=lambda s: True)
    assert stretches() == [(16, 0.0, 2 * env.dt, 1)]
    with pytest.raises(evaluation.EvaluationPaused):
        evaluation.run_episodes(player, (), **args, pace_log=True, state_file=state, should_stop=lambda s: True)
    assert stretches() == [(16, 2 * env.dt, 4 * env.dt, 1)]

    # two rounds in one call: the second replays the sizes the first compiled, so no line of it says "compile"
    two = dict(args, num_episodes=32)
    evaluation.run_episodes(player, (), **two, pace_log=True)
    err = capsys.readouterr().err.strip().splitlines()
    first, second = [e for e in err if "round 1/2" in e], [e for e in err if "round 2/2" in e]
    compiled = [e for e in err if e.startswith("compiled: ")]
    assert len(first) == len(second) == 5 and len(err) == 10 + len(compiled)
    # each of the five sizes compiled once, in the first round, where its pace line gives the compile apart
    assert [re.findall(r"1 x (\d+) envs", e) for e in compiled] == [["16"], ["8"], ["4"], ["2"], ["1"]]
    assert err.index(compiled[-1]) < err.index(second[0])
    assert all("its compile before them" in e for e in first) and not any("compile" in e for e in second)
    # paused after every chunk (and between the rounds): one line per call, each of one chunk and new to its call,
    # the spans of each round contiguous from 0
    state.unlink(missing_ok=True)
    spans: dict[str, list[tuple[float, float]]] = {"1/2": [], "2/2": []}
    for _ in range(80):
        try:
            evaluation.run_episodes(player, (), **two, pace_log=True, state_file=state, should_stop=lambda s: True)
            done = True
        except evaluation.EvaluationPaused:
            done = False
        compiled, lines = _split(capsys.readouterr().err.strip().splitlines())
        assert len(compiled) == 1 and len(lines) == 1, lines  # each call compiles the one size it plays
        assert " 1 chunk of " in lines[0] and "its compile before them" in lines[0], lines
        got = re.search(r"round (\d/2), 1 x \d+ envs, ([\d.]+)-([\d.]+) sim s", lines[0])
        assert got is not None
        spans[got[1]].append((float(got[2]), float(got[3])))
        if done:
            break
    assert done and not state.exists()
    for round_spans in spans.values():
        assert round_spans[0][0] == 0 and round_spans[-1][1] == pytest.approx(50 * env.dt)
        assert all(a[1] == pytest.approx(b[0]) for a, b in zip(round_spans, round_spans[1:]))
