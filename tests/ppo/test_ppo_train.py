"""Training step: augmented minibatch sizes and behaviour log-probs of mirrored samples, the NaN guard, no NaN in a
checkpoint, and the data-parallel path (2 CPU devices in a subprocess) against one device."""

import dataclasses
import json
import os
import subprocess
import sys

import jax
import jax.numpy as jnp
import numpy as np
import optax
import pytest

from envs.toy import MirrorPointMass
from ppo import checkpoint as ckpt_lib
from ppo import normalization
from ppo import symmetry as sym_lib
from ppo.config import PPOConfig
from ppo.step import behaviour_log_prob_fn, sgd_minibatch_step
from ppo.trainer import make_train

SMALL = dict(num_envs=8, unroll_length=8, num_minibatches=2, num_epochs=2, episode_length=20, total_steps=8 * 8 * 4)


@pytest.fixture(scope="module")
def full_sym():
    """A trainer with sym_ratio = 1 and a free (untied) log-std, one iteration done."""
    trainer = make_train(MirrorPointMass(), PPOConfig(sym_ratio=1.0, tie_log_std=False, **SMALL))
    state, env_state = trainer.init(0)
    state, env_state, metrics = trainer.train(state, env_state, 1)
    return trainer, state, env_state, jax.device_get(metrics)


@pytest.mark.slow
def test_the_sensitivity_diagnostics_describe_the_behaviour_policy(full_sym):
    """``policy_param_norm`` and ``obs_std_min`` of an iteration are those of the state it started from."""
    trainer, _, _, metrics = full_sym
    start, _ = trainer.init(0)
    np.testing.assert_allclose(metrics["policy_param_norm"][0], optax.tree.norm(start.params.policy), rtol=1e-5)
    np.testing.assert_allclose(metrics["obs_std_min"][0], jnp.min(normalization.std(start.normalizer)), rtol=1e-5)
    assert 0 < float(metrics["obs_std_min"][0]) < 1  # seeded from the reset observations, not the identity


def test_full_symmetry_doubles_the_minibatch(full_sym):
    trainer, state, _, metrics = full_sym
    m = trainer.config.minibatch_size
    assert m == 8 * 8 // 2
    assert int(metrics["minibatch_samples"][0]) == 2 * m
    assert int(metrics["nan_skips"][0]) == 0 and float(metrics["grad_norm"][0]) > 0


def _minibatch(obs_size, action_size, m=32):
    rng = np.random.default_rng(1)
    return sym_lib.Samples(
        obs=jnp.asarray(rng.normal(size=(m, obs_size)), jnp.float32),
        action=jnp.asarray(rng.normal(scale=0.5, size=(m, action_size)), jnp.float32),
        log_prob=jnp.zeros(m),  # replaced below by the behaviour log-probs of the originals
        advantage=jnp.linspace(-1.0, 1.0, m),
        target_value=jnp.zeros(m),
    )


@pytest.mark.slow
def test_mirrored_old_log_probs_recompute_and_copy(full_sym):
    trainer, state, _, _ = full_sym
    params = state.params.replace(policy=jax.tree.map(lambda x: x, state.params.policy))
    log_std = np.random.default_rng(0).normal(scale=0.5, size=4).astype(np.float32)
    params.policy["params"]["log_std"] = jnp.asarray(log_std)  # an asymmetric policy: log_std[g] != log_std
    ctx, sym = trainer.ctx, trainer.symmetry
    policy_mean = jax.jit(
        lambda o: ctx.networks.policy.apply(params.policy, normalization.normalize(state.normalizer, o))[0]
    )

    def np_log_prob(obs, action):  # independent numpy evaluation of log pi_old(action | obs)
        z = (np.asarray(action) - np.asarray(policy_mean(jnp.asarray(obs)))) / np.exp(log_std)
        return np.sum(-0.5 * z**2 - log_std - 0.5 * np.log(2 * np.pi), axis=-1)

    mb = _minibatch(trainer.obs_size, trainer.action_size)
    mb = mb.replace(log_prob=jnp.asarray(np_log_prob(mb.obs, mb.action), jnp.float32))
    behaviour = behaviour_log_prob_fn(ctx, params, state.normalizer)
    obs_m = np.asarray(mb.obs)[:, sym.obs.perm] * sym.obs.sign  # f(S)
    act_m = np.asarray(mb.action)[:, sym.action.perm] * sym.action.sign  # g(A)
    # recompute: the behaviour policy's log pi_old(g(A) | f(S)), not a copy
    aug = jax.jit(
        lambda b: sym_lib.augment_minibatch(b, 32, sym, behaviour, mirror_logprob="recompute", weight_clip=0.0)
    )(mb)
    assert aug.size == 64
    np.testing.assert_allclose(aug.obs[32:], obs_m, rtol=1e-6)
    np.testing.assert_allclose(aug.log_prob[32:], np_log_prob(obs_m, act_m), rtol=1e-5, atol=1e-5)
    assert np.max(np.abs(np.asarray(aug.log_prob[32:]) - np.asarray(mb.log_prob))) > 0.1  # not a copy
    # copy: the original's log pi_old(A | S), the behaviour density of the mirrored pair; the behaviour policy is not
    # even evaluated (weight clip off)
    boom = lambda o, a: (_ for _ in ()).throw(AssertionError("behaviour log-prob evaluated"))
    aug = sym_lib.augment_minibatch(mb, 32, sym, boom, mirror_logprob="copy", weight_clip=0.0)
    np.testing.assert_array_equal(aug.log_prob[32:], mb.log_prob)
    np.testing.assert_allclose(aug.action[32:], act_m, rtol=1e-6)
    with pytest.raises(ValueError, match="mirror_logprob"):
        sym_lib.augment_minibatch(mb, 32, sym, behaviour, mirror_logprob="copied", weight_clip=0.0)
    # once per iteration (the whole batch, one forward pass): the same numbers, and the minibatch step no longer
    # evaluates the behaviour policy
    pre = jax.jit(lambda b: sym_lib.mirror_log_probs(b, sym, behaviour))(mb)
    np.testing.assert_allclose(pre.mirror_log_prob, np_log_prob(obs_m, act_m), rtol=1e-5, atol=1e-5)
    aug = sym_lib.augment_minibatch(pre, 32, sym, boom, mirror_logprob="recompute", weight_clip=1.0)
    np.testing.assert_array_equal(aug.log_prob[32:], pre.mirror_log_prob[:32])
    assert aug.mirror_log_prob is None and aug.size == 64

    # Through the real update, first step (params == behaviour): every ORIGINAL ratio is 1, so approx_kl (originals
    # only) is 0. recompute: mirrored ratios are 1 too; copy: their log-ratio is log pi(g(A)|f(S)) - log pi(A|S).
    carry = (params, trainer.optimizer.init(params))
    log_ratio = np_log_prob(obs_m, act_m) - np.asarray(mb.log_prob)
    for mode, kl_mirrored in (("recompute", 0.0), ("copy", np.mean(np.expm1(log_ratio) - log_ratio))):
        one_device = dataclasses.replace(
            ctx, axis_name=None, config=dataclasses.replace(ctx.config, mirror_logprob=mode)
        )
        step = jax.jit(
            lambda c, b: sgd_minibatch_step(c, b, ctx=one_device, behaviour=params, normalizer=state.normalizer)
        )
        _, metrics = step(carry, mb)
        assert float(metrics["approx_kl"]) < 1e-6 and float(metrics["clip_frac"]) == 0.0
        np.testing.assert_allclose(float(metrics["approx_kl_mirrored"]), kl_mirrored, rtol=1e-3, atol=1e-6)
    assert kl_mirrored > 1e-3


@pytest.mark.slow
def test_nan_guard_skips_poisoned_updates_and_no_nan_checkpoint(tmp_path, full_sym):
    trainer, state, env_state, _ = full_sym
    state, env_state = jax.tree.map(jnp.copy, (state, env_state))  # train() donates its inputs
    before = jax.device_get(state)
    poisoned = env_state.replace(obs=env_state.obs.at[3].set(jnp.nan))  # one env's observation is NaN
    ckpt = ckpt_lib.Checkpointer(tmp_path / "ckpt")
    assert not ckpt.save(1, state, poisoned, {}) and ckpt.all_steps() == []  # refused, nothing written

    state1, env1, m1 = trainer.train(state, poisoned, 1)
    updates = trainer.config.num_epochs * trainer.config.num_minibatches
    # the NaN sample makes every update non-finite (advantages are normalised over the whole batch): all skipped
    assert int(m1["nan_skips"][0]) == updates and int(state1.nan_skips) == updates
    assert int(state1.num_updates) == int(before.num_updates)
    jax.tree.map(np.testing.assert_array_equal, jax.device_get(state1.params), before.params)
    jax.tree.map(np.testing.assert_array_equal, jax.device_get(state1.opt_state), before.opt_state)
    # the NaN row is left out of the observation statistics; the env terminated the bad episode and reset it
    assert int(m1["obs_nonfinite"][0]) == 1
    added = 2 * (trainer.config.steps_per_iteration - 1)  # {s} U {f(s)} of every finite row
    assert float(state1.normalizer.count) == float(before.normalizer.count) + added
    assert ckpt_lib.all_finite(state1) and ckpt_lib.all_finite(env1)
    assert ckpt.save(2, state1, env1, {})

    state2, env2, m2 = trainer.train(state1, env1, 1)  # and training goes on normally
    assert int(m2["nan_skips"][0]) == 0 and int(state2.num_updates) == int(before.num_updates) + updates
    bad = state2.replace(normalizer=state2.normalizer.replace(mean=state2.normalizer.mean.at[0].set(jnp.nan)))
    assert not ckpt.save(3, bad, env2, {})
    assert ckpt.all_steps() == [2]
    ckpt.close()


@pytest.mark.slow
def test_long_run_with_injected_nan_physics_and_observations(tmp_path, full_sym):
    """300 iterations with faults injected between iterations into random envs: NaN physics states (the env's guard
    must end those episodes before anything reaches the learner) every 3rd iteration, and NaN observations (which
    reach the learner) every 7th. Ends with finite params; every checkpoint written restores finite; the trainer's
    counters equal what was injected: one left-out observation row per poisoned observation, all updates of an
    iteration with a poisoned observation skipped, none otherwise."""
    trainer, state, env_state, _ = full_sym
    state, env_state = jax.tree.map(jnp.copy, (state, env_state))
    rng = np.random.default_rng(0)
    updates = trainer.config.num_epochs * trainer.config.num_minibatches
    num_envs = trainer.config.num_envs
    ckpt = ckpt_lib.Checkpointer(tmp_path / "ckpt", max_to_keep=None)
    injected_obs = poisoned_iterations = 0
    skips = nonfinite_rows = 0
    skips_before = int(state.nan_skips)
    for it in range(1, 301):
        if it % 3 == 0:
            envs = rng.choice(num_envs, size=rng.integers(1, 4), replace=False)
            pos = env_state.pipeline_state["pos"].at[envs, rng.integers(0, 2)].set(jnp.nan)
            env_state = env_state.replace(pipeline_state={**env_state.pipeline_state, "pos": pos})
        if it % 7 == 0:
            envs = rng.choice(num_envs, size=rng.integers(1, 3), replace=False)
            env_state = env_state.replace(obs=env_state.obs.at[envs, rng.integers(0, 6)].set(jnp.nan))
            injected_obs += len(envs)
            poisoned_iterations += 1
        state, env_state, m = trainer.train(state, env_state, 1)
        skips += int(m["nan_skips"][0])
        nonfinite_rows += int(m["obs_nonfinite"][0])
        # a NaN physics state never reaches the learner: the env ends that episode and the auto-reset replaces it
        assert ckpt_lib.all_finite(env_state), it
        if it % 25 == 0:
            assert ckpt.save(it, state, env_state, {"iteration": it})
    assert nonfinite_rows == injected_obs and injected_obs >= poisoned_iterations == 42
    assert skips == poisoned_iterations * updates and int(state.nan_skips) - skips_before == skips
    assert int(state.iteration) == 301 and ckpt_lib.all_finite(state.params)
    abstract = jax.tree.map(lambda x: jax.ShapeDtypeStruct(x.shape, x.dtype), (state, env_state))
    assert ckpt.all_steps() == list(range(25, 301, 25))
    for step in ckpt.all_steps():
        restored_state, restored_env, meta = ckpt.restore(step, *abstract)
        assert meta["iteration"] == step and int(restored_state.iteration) == step + 1
        assert ckpt_lib.all_finite(restored_state) and ckpt_lib.all_finite(restored_env)
    ckpt.close()


MULTI_DEVICE_SCRIPT = r"""
import dataclasses, json
import jax, numpy as np
from envs.toy import MirrorPointMass
from ppo.config import PPOConfig
from ppo.trainer import make_train
assert jax.device_count() == 2, jax.devices()
# one minibatch per epoch so that the per-device shuffles do not matter; rollout noise is keyed by global env id
cfg = PPOConfig(num_envs=4, unroll_length=6, num_minibatches=1, num_epochs=2, episode_length=10, sym_ratio=1.0,
                total_steps=4 * 6 * 3)
out = {}
for n in (1, 2):
    t = make_train(MirrorPointMass(), cfg, devices=jax.devices()[:n])
    s, e = t.init(0)
    s, e, m = t.train(s, e, 3)
    out[n] = (jax.device_get(s), jax.device_get(e.obs), jax.device_get(m))
    if n == 2:
        shards = e.obs.addressable_shards
        devices_ok = len({sh.device for sh in shards}) == 2 and all(sh.data.shape[0] == 2 for sh in shards)
        replicated = s.params.policy["params"]["log_std"].sharding.is_fully_replicated
# two seeds over the two devices: K one-seed inits stacked, envs still split on axis 1, the restore target alike
t = make_train(MirrorPointMass(), dataclasses.replace(cfg, num_seeds=2))
s, e = t.init(0)
abstract = jax.tree.leaves(t.abstract_state())
shards = e.obs.addressable_shards
seeds_ok = (len({sh.device for sh in shards}) == 2 and all(sh.data.shape[:2] == (2, 2) for sh in shards)
            and all(a.sharding.is_equivalent_to(b.sharding, b.ndim) and a.shape == b.shape
                    for a, b in zip(abstract, jax.tree.leaves((s, e)))))
(s1, o1, m1), (s2, o2, m2) = out[1], out[2]
diff = max(float(np.max(np.abs(a - b))) for a, b in zip(jax.tree.leaves(s1.params), jax.tree.leaves(s2.params)))
print(json.dumps({"param_diff": diff, "obs_diff": float(np.max(np.abs(o1 - o2))),
                  "moved": max(float(np.max(np.abs(a))) for a in jax.tree.leaves(s2.params.policy)),
                  "env_steps": int(s2.env_steps), "episodes": float(np.sum(m2["episode/episodes"])),
                  "episodes_1": float(np.sum(m1["episode/episodes"])), "devices_ok": devices_ok,
                  "replicated": replicated, "count": [float(s1.normalizer.count), float(s2.normalizer.count)],
                  "seeds_ok": seeds_ok}))
"""


@pytest.mark.slow
def test_two_devices_match_one_device():
    flags = f"{os.environ.get('XLA_FLAGS', '')} --xla_force_host_platform_device_count=2".strip()
    env = {**os.environ, "XLA_FLAGS": flags, "JAX_PLATFORMS": "cpu"}
    proc = subprocess.run(
        [sys.executable, "-c", MULTI_DEVICE_SCRIPT], env=env, capture_output=True, text=True, timeout=300
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    result = json.loads(proc.stdout.strip().splitlines()[-1])
    assert result["devices_ok"] and result["replicated"] and result["seeds_ok"]
    assert (
        result["env_steps"] == 72 and result["count"][0] == result["count"][1] == 152
    )  # {s} U {f(s)}: 4 resets + 3 iters
    assert result["episodes"] == result["episodes_1"] > 0  # same episodes ended (resets included)
    assert result["obs_diff"] < 1e-4
    assert result["param_diff"] < 1e-5, result  # gradients averaged over devices == one-device gradient


@pytest.mark.slow
def test_one_compiled_chunk_serves_shorter_chunks():
    """A chunk compiled for 3 iterations runs 1 or 2 of them; 1 + 2 iterations end exactly where 3 do."""
    trainer = make_train(MirrorPointMass(), PPOConfig(sym_ratio=0.5, **SMALL))
    state, env_state = trainer.init(0)
    assert trainer.compile(3, state, env_state) > 0
    assert trainer.compile(2, state, env_state) == 0.0  # served by the capacity-3 chunk
    s3, e3, m3 = trainer.train(*trainer.init(0), 3)
    s1, e1, m1 = trainer.train(*trainer.init(0), 1)
    s12, e12, m2 = trainer.train(s1, e1, 2)
    assert list(trainer._compiled) == [3]  # no other executable was built
    assert m1["loss"].shape == (1,) and m2["loss"].shape == (2,) and m3["loss"].shape == (3,)
    assert int(s12.iteration) == int(s3.iteration) == 3 and int(s12.env_steps) == int(s3.env_steps)
    for a, b in zip(jax.tree.leaves((s3, e3.obs)), jax.tree.leaves((s12, e12.obs))):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
    np.testing.assert_array_equal(np.concatenate([m1["loss"], m2["loss"]]), m3["loss"])


@pytest.mark.slow
def test_num_seeds_matches_one_seed_runs():
    """num_seeds=2 starts from exactly the one-seed inits of seeds 3 and 4 (stacked) and trains them vmapped in one
    program: each equals its one-seed run to float32 round-off."""
    cfg = PPOConfig(sym_ratio=0.5, **SMALL)
    multi = make_train(MirrorPointMass(), dataclasses.replace(cfg, num_seeds=2))
    state, env_state = multi.init(3)
    assert state.iteration.shape == (2,) and env_state.obs.shape == (2, 8, 6)
    single = make_train(MirrorPointMass(), cfg)
    for i, seed in enumerate((3, 4)):
        for a, b in zip(jax.tree.leaves(single.init(seed)), jax.tree.leaves(multi.seed_slice((state, env_state), i))):
            np.testing.assert_array_equal(np.asarray(b), np.asarray(a))
    state, env_state, metrics = multi.train(state, env_state, 2)
    assert metrics["loss"].shape == (2, 2)  # [iterations, seeds]
    for i, seed in enumerate((3, 4)):
        s, e, m = single.train(*single.init(seed), 2)
        ref, got = jax.device_get((s, e.obs)), jax.device_get(multi.seed_slice((state, env_state.obs), i))
        for a, b in zip(jax.tree.leaves(ref), jax.tree.leaves(got)):
            np.testing.assert_allclose(np.asarray(b), np.asarray(a), rtol=1e-4, atol=1e-5)
        np.testing.assert_allclose(np.asarray(metrics["loss"][:, i]), np.asarray(m["loss"]), rtol=1e-4, atol=1e-5)
    a, b = multi.seed_slice(state.params.policy, 0), multi.seed_slice(state.params.policy, 1)
    assert max(float(jnp.max(jnp.abs(x - y))) for x, y in zip(jax.tree.leaves(a), jax.tree.leaves(b))) > 1e-3


@pytest.mark.slow
def test_normaliser_is_seeded_from_the_reset_observations():
    """Before the first update the statistics hold the reset observations and their mirrors (8 envs -> 16 rows)."""
    trainer = make_train(MirrorPointMass(), PPOConfig(**SMALL))
    state, env_state = trainer.init(0)
    assert float(state.normalizer.count) == 16
    obs = np.asarray(env_state.obs)
    both = np.concatenate([obs, obs[:, trainer.symmetry.obs.perm] * trainer.symmetry.obs.sign])
    np.testing.assert_allclose(state.normalizer.mean, both.mean(0), rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(normalization.std(state.normalizer), both.std(0), rtol=1e-3, atol=1e-3)
    off = make_train(MirrorPointMass(), PPOConfig(normalize_observations=False, **SMALL))
    assert float(off.init(0)[0].normalizer.count) == 0


def test_separate_gradient_clip_per_network():
    """Each of actor and critic is clipped to max_grad_norm on its own; one global norm would scale both together."""
    from ppo.networks import AgentParams
    from ppo.optimizer import clip_by_part_norm

    grads = AgentParams(policy={"w": jnp.array([0.3, 0.4])}, value={"w": jnp.array([30.0, 40.0])})
    clip = clip_by_part_norm(1.0)
    out, _ = clip.update(grads, clip.init(grads))
    np.testing.assert_allclose(out.policy["w"], [0.3, 0.4], rtol=1e-6)  # norm 0.5: untouched
    np.testing.assert_allclose(out.value["w"], [0.6, 0.8], rtol=1e-6)  # norm 50 -> 1


def test_rollout_to_gae_wiring_with_a_known_termination_and_truncation(full_sym):
    """advantage_batch (what training_step feeds the epochs) on a hand-built rollout: a termination does not
    bootstrap, a truncation bootstraps from the TRUE next obs (not the following reset obs), both cut the trace, the
    reward is scaled; against a numpy forward-view reference. Swapping the two flags changes the result."""
    from ppo.rollout import Transition
    from ppo.step import advantage_batch

    trainer, state, _, _ = full_sym
    t_len, b, gamma, lam, scale = 5, 2, 0.9, 0.8, 2.0
    rng = np.random.default_rng(4)
    obs = rng.normal(size=(t_len, b, trainer.obs_size)).astype(np.float32)
    next_obs = rng.normal(size=(t_len, b, trainer.obs_size)).astype(np.float32)  # never the following obs
    term, trunc = np.zeros((t_len, b), np.float32), np.zeros((t_len, b), np.float32)
    term[1, 0], trunc[2, 1] = 1.0, 1.0
    traj = Transition(
        obs=jnp.asarray(obs),
        action=jnp.zeros((t_len, b, trainer.action_size)),
        log_prob=jnp.zeros((t_len, b)),
        reward=jnp.asarray(rng.normal(size=(t_len, b)), jnp.float32),
        next_obs=jnp.asarray(next_obs),
        termination=jnp.asarray(term),
        truncation=jnp.asarray(trunc),
    )
    config = dataclasses.replace(
        trainer.config,
        discount=gamma,
        gae_lambda=lam,
        reward_scaling=scale,
        normalize_advantage=False,
        normalize_value=False,
    )
    ctx = dataclasses.replace(trainer.ctx, axis_name=None, config=config)
    value = lambda o: np.asarray(
        ctx.networks.value.apply(
            state.params.value, normalization.normalize(state.normalizer, jnp.asarray(o), clip=config.obs_clip)
        )
    )
    v, v_next = value(obs), value(next_obs)
    r = np.asarray(traj.reward) * scale
    ref = np.zeros((t_len, b))
    for e in range(b):
        for t in range(t_len):  # forward view: sum_l (gamma lambda)^l delta_{t+l} until the episode ends
            total, w = 0.0, 1.0
            for u in range(t, t_len):
                total += w * (r[u, e] + gamma * (1 - term[u, e]) * v_next[u, e] - v[u, e])
                if term[u, e] or trunc[u, e]:
                    break
                w *= gamma * lam
            ref[t, e] = total
    batch, values = jax.jit(lambda tr: advantage_batch(ctx, state.params, state.normalizer, tr))(traj)
    np.testing.assert_allclose(np.asarray(values), v, rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(np.asarray(batch.advantage).reshape(t_len, b), ref, rtol=1e-4, atol=1e-5)
    np.testing.assert_allclose(np.asarray(batch.target_value).reshape(t_len, b), ref + v, rtol=1e-4, atol=1e-5)
    swapped = traj.replace(termination=traj.truncation, truncation=traj.termination)
    other, _ = jax.jit(lambda tr: advantage_batch(ctx, state.params, state.normalizer, tr))(swapped)
    assert np.max(np.abs(np.asarray(other.advantage) - np.asarray(batch.advantage))) > 1e-2


def test_collect_rollout_keeps_the_terminal_obs_and_the_flags_apart(full_sym):
    """In a real rollout past the episode cap: where an episode ended, next_obs is the state reached (not the reset
    obs that follows), elsewhere it is the following obs; a truncation is never a termination."""
    from ppo import rollout as rollout_lib
    from ppo.step import local_env_ids

    trainer, state, env_state, _ = full_sym
    ctx = trainer.ctx
    run = jax.jit(
        lambda s, e: rollout_lib.collect_rollout(
            ctx.env, ctx.networks, s.params, s.normalizer, e, jax.random.PRNGKey(0), 30, local_env_ids(8, None)
        )
    )
    _, traj, _ = run(state, env_state)
    obs, nxt = np.asarray(traj.obs), np.asarray(traj.next_obs)
    term, trunc = np.asarray(traj.termination), np.asarray(traj.truncation)
    done = np.maximum(term, trunc)[:-1] > 0
    assert trunc.sum() >= 8 and np.all(term * trunc == 0)  # every env reaches the 20-step cap within 30 steps
    same = np.all(np.isclose(nxt[:-1], obs[1:]), axis=-1)
    assert np.all(same[~done]) and not np.any(same[done])


@pytest.mark.slow
def test_augmented_update_equals_the_loss_on_the_explicit_batch(full_sym):
    """sgd_minibatch_step at sym_ratio 1/2 on M = 16 samples: its loss is ppo_loss on the batch built by hand from
    numpy (the 16 originals, then f(S), g(A), Ad, V of the first k = 8), and its update is one Adam step on that
    batch's gradient."""
    import optax

    from ppo import losses
    from ppo.step import loss_config

    trainer, state, _, _ = full_sym
    config = dataclasses.replace(trainer.config, sym_ratio=0.5, lr_schedule="linear")  # no KL-driven lr change
    sym = trainer.symmetry
    ctx = dataclasses.replace(trainer.ctx, axis_name=None, config=config)
    mb = _minibatch(trainer.obs_size, trainer.action_size, m=16)
    k = sym_lib.num_mirrored(16, 0.5)
    assert k == 8
    o, a = np.asarray(mb.obs), np.asarray(mb.action)
    explicit = sym_lib.Samples(
        obs=jnp.asarray(np.concatenate([o, o[:k][:, sym.obs.perm] * sym.obs.sign])),
        action=jnp.asarray(np.concatenate([a, a[:k][:, sym.action.perm] * sym.action.sign])),
        log_prob=jnp.concatenate([mb.log_prob, mb.log_prob[:k]]),  # copy: the original's old log-prob
        advantage=jnp.concatenate([mb.advantage, mb.advantage[:k]]),
        target_value=jnp.concatenate([mb.target_value, mb.target_value[:k]]),
        weight=jnp.ones(16 + k),
    )
    loss_fn = lambda p, batch: losses.ppo_loss(
        p, batch, ctx.networks, state.normalizer, loss_config(config), 16, sym.action
    )
    (loss_ref, _), grads = jax.value_and_grad(loss_fn, has_aux=True)(state.params, explicit)

    # the step's static sizes for M = 16: 16 originals, 8 mirrored
    step_ctx = dataclasses.replace(
        ctx, config=dataclasses.replace(config, num_envs=16, unroll_length=1, num_minibatches=1), num_local_envs=16
    )
    assert step_ctx.local_minibatch_size == 16 and step_ctx.num_mirrored == k
    opt_state = step_ctx.optimizer.init(state.params)
    (params, _), metrics = jax.jit(
        lambda c, b: sgd_minibatch_step(c, b, ctx=step_ctx, behaviour=state.params, normalizer=state.normalizer)
    )((state.params, opt_state), mb)
    np.testing.assert_allclose(float(metrics["loss"]), float(loss_ref), rtol=1e-5)
    updates, _ = step_ctx.optimizer.update(grads, opt_state, state.params)
    expected = optax.apply_updates(state.params, updates)
    for x, y in zip(jax.tree.leaves(params), jax.tree.leaves(expected)):
        np.testing.assert_allclose(np.asarray(x), np.asarray(y), rtol=1e-5, atol=1e-7)


@pytest.mark.slow
def test_first_minibatch_ratio_is_one_and_lr_follows_the_schedule(full_sym):
    """One minibatch, one epoch: the update's samples were collected with exactly the params and normaliser the
    loss uses (the normaliser is updated after the epochs), so approx_kl and clip_frac are 0. The LR logged after an
    iteration (lr_schedule=linear) is the schedule's value at the iteration's last update."""
    linear = make_train(MirrorPointMass(), PPOConfig(**SMALL, lr_schedule="linear"))
    s, e = linear.init(0)
    _, _, metrics = linear.train(s, e, 1)
    cfg = linear.config
    updates = cfg.num_epochs * cfg.num_minibatches
    np.testing.assert_allclose(
        float(np.asarray(metrics["learning_rate"]).reshape(-1)[0]),
        cfg.learning_rate * (1 - (updates - 1) / cfg.num_updates),
        rtol=1e-5,
    )
    one = make_train(MirrorPointMass(), PPOConfig(**{**SMALL, "num_minibatches": 1, "num_epochs": 1}))
    s, e = one.init(1)
    _, _, m = one.train(s, e, 1)
    m = jax.device_get(m)
    assert float(np.asarray(m["approx_kl"]).reshape(-1)[0]) < 1e-7
    assert float(np.asarray(m["clip_frac"]).reshape(-1)[0]) == 0.0


def test_rollout_only_fn_collects_the_trainers_rollouts_without_updating(full_sym):
    """The benchmarks' ceiling: num_iterations rollouts of the trainer's env and policy, params untouched."""
    trainer, state, env_state, _ = full_sym
    run = trainer.rollout_only_fn(2)
    env_after, reward = run(state, jax.tree.map(jnp.copy, env_state))
    steps = 2 * trainer.config.steps_per_iteration  # 2 x 8 envs x 8 steps
    # the toy's reward 1 - NNI / 2 lies in [0.5, 1] per step (0 on a non-finite step: none here)
    assert 0.5 * steps <= float(reward) <= steps
    assert not np.array_equal(np.asarray(env_after.obs), np.asarray(env_state.obs))


def test_random_initial_age_spreads_the_first_truncations_and_changes_nothing_else():
    """random_initial_age: a fresh run's envs start at ages drawn from [0, cap) (legged_gym's init_at_random_ep_len)
    with the same physical states, weights and keys as at age 0; stepped with zero actions (the toy rests at its
    start), age 0 truncates every env at the cap's step, the spread ages over many steps, each within one cap."""
    small = {**SMALL, "num_envs": 32}
    plain = make_train(MirrorPointMass(), PPOConfig(**small))
    spread = make_train(MirrorPointMass(), PPOConfig(**small, random_initial_age=True))
    cap = spread.episode_steps
    s0, e0 = plain.init(0)
    s1, e1 = spread.init(0)
    for a, b in zip(jax.tree.leaves((s0, e0.obs, e0.pipeline_state)), jax.tree.leaves((s1, e1.obs, e1.pipeline_state))):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
    ages = np.asarray(e1.info["steps"])
    assert np.all(np.asarray(e0.info["steps"]) == 0)
    assert ages.min() >= 0 and ages.max() < cap and np.unique(ages).size >= 10
    step = jax.jit(spread.env.step)  # the wrappers are the same for both trainers
    zeros = jnp.zeros((32, spread.action_size))
    first = {}
    for name, env_state in (("plain", e0), ("spread", e1)):
        ends = np.full(32, -1)
        for t in range(1, cap + 1):
            env_state = step(env_state, zeros)
            hit = (np.asarray(env_state.info["truncation"]) > 0) & (ends < 0)
            ends[hit] = t
        first[name] = ends
    np.testing.assert_array_equal(first["plain"], cap)
    np.testing.assert_array_equal(first["spread"], cap - ages)
