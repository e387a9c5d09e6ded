"""Training step: augmented minibatch sizes and behaviour log-probs of mirrored samples, the NaN guard, no NaN in a
checkpoint, and the data-parallel path (2 CPU devices in a subprocess) against one device."""

import dataclasses
import json
import os
import subprocess
import sys
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from toy_env import MirrorPointMass

from ppo import checkpoint as ckpt_lib
from ppo import normalization
from ppo import symmetry as sym_lib
from ppo.train import PPOConfig, behaviour_log_prob_fn, make_train, sgd_minibatch_step

SMALL = dict(num_envs=8, unroll_length=8, num_minibatches=2, num_epochs=2, episode_length=20, total_steps=8 * 8 * 4)


@pytest.fixture(scope="module")
def full_sym():
    """A trainer with sym_ratio = 1, one iteration done, and an asymmetric policy (random log-std)."""
    trainer = make_train(MirrorPointMass(), PPOConfig(sym_ratio=1.0, **SMALL))
    state, env_state = trainer.init(0)
    state, env_state, metrics = trainer.train(state, env_state, 1)
    return trainer, state, env_state, jax.device_get(metrics)


def test_full_symmetry_doubles_the_minibatch(full_sym):
    trainer, state, _, metrics = full_sym
    m = trainer.config.minibatch_size
    assert m == 8 * 8 // 2
    assert int(metrics["minibatch_samples"][0]) == 2 * m
    assert int(metrics["nan_skips"][0]) == 0 and float(metrics["grad_norm"][0]) > 0


def _minibatch(obs_size, action_size, m=32):
    rng = np.random.default_rng(1)
    return sym_lib.Minibatch(
        obs=jnp.asarray(rng.normal(size=(m, obs_size)), jnp.float32),
        action=jnp.asarray(rng.normal(scale=0.5, size=(m, action_size)), jnp.float32),
        log_prob=jnp.zeros(m),  # replaced below by the behaviour log-probs of the originals
        advantage=jnp.linspace(-1.0, 1.0, m),
        target_value=jnp.zeros(m),
    )


def test_mirrored_old_log_probs_are_the_behaviour_policys(full_sym):
    trainer, state, _, _ = full_sym
    params = state.params.replace(policy=jax.tree.map(lambda x: x, state.params.policy))
    log_std = np.random.default_rng(0).normal(scale=0.5, size=4).astype(np.float32)
    params.policy["params"]["log_std"] = jnp.asarray(log_std)  # an asymmetric policy: log_std[g] != log_std
    ctx, sym = trainer.ctx, trainer.symmetry
    policy_mean = jax.jit(
        lambda o: ctx.networks.policy.apply(params.policy, normalization.normalize(state.normalizer, o))[0])

    def np_log_prob(obs, action):  # independent numpy evaluation of log pi_old(action | obs)
        z = (np.asarray(action) - np.asarray(policy_mean(jnp.asarray(obs)))) / np.exp(log_std)
        return np.sum(-0.5 * z**2 - log_std - 0.5 * np.log(2 * np.pi), axis=-1)

    mb = _minibatch(trainer.obs_size, trainer.action_size)
    mb = mb.replace(log_prob=jnp.asarray(np_log_prob(mb.obs, mb.action), jnp.float32))
    behaviour = behaviour_log_prob_fn(ctx, params, state.normalizer)
    aug = jax.jit(lambda b: sym_lib.augment_minibatch(b, 32, sym, behaviour))(mb)
    assert aug.size == 64
    obs_m = np.asarray(mb.obs)[:, sym.obs.perm] * sym.obs.sign  # f(S)
    act_m = np.asarray(mb.action)[:, sym.action.perm] * sym.action.sign  # g(A)
    np.testing.assert_allclose(aug.log_prob[32:], np_log_prob(obs_m, act_m), rtol=1e-5, atol=1e-5)
    assert np.max(np.abs(np.asarray(aug.log_prob[32:]) - np.asarray(mb.log_prob))) > 0.1  # not a copy

    # Through the real update: at the first step params == behaviour, so every ratio (mirrored ones included) is 1
    # and the approximate KL is 0. Copying the originals' log-probs (the rsl_rl way) would not give that.
    carry = (params, trainer.optimizer.init(params))
    one_device = dataclasses.replace(ctx, axis_name=None)
    step = jax.jit(lambda c, b: sgd_minibatch_step(c, b, ctx=one_device, behaviour=params, normalizer=state.normalizer))
    _, metrics = step(carry, mb)
    assert float(metrics["approx_kl"]) < 1e-6 and float(metrics["clip_frac"]) == 0.0
    log_ratio = np_log_prob(obs_m, act_m) - np.asarray(mb.log_prob)  # what a copied old log-prob would give
    assert np.mean(np.exp(log_ratio) - 1 - log_ratio) > 1e-3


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


MULTI_DEVICE_SCRIPT = r"""
import json, sys
import jax, numpy as np
sys.path.insert(0, sys.argv[1])
from toy_env import MirrorPointMass
from ppo.train import PPOConfig, make_train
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
(s1, o1, m1), (s2, o2, m2) = out[1], out[2]
diff = max(float(np.max(np.abs(a - b))) for a, b in zip(jax.tree.leaves(s1.params), jax.tree.leaves(s2.params)))
print(json.dumps({"param_diff": diff, "obs_diff": float(np.max(np.abs(o1 - o2))),
                  "moved": max(float(np.max(np.abs(a))) for a in jax.tree.leaves(s2.params.policy)),
                  "env_steps": int(s2.env_steps), "episodes": float(np.sum(m2["episode/episodes"])),
                  "episodes_1": float(np.sum(m1["episode/episodes"])), "devices_ok": devices_ok,
                  "replicated": replicated, "count": [float(s1.normalizer.count), float(s2.normalizer.count)]}))
"""


def test_two_devices_match_one_device():
    env = {**os.environ, "XLA_FLAGS": "--xla_force_host_platform_device_count=2", "JAX_PLATFORMS": "cpu"}
    proc = subprocess.run([sys.executable, "-c", MULTI_DEVICE_SCRIPT, str(Path(__file__).parent)], env=env,
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-3000:]
    result = json.loads(proc.stdout.strip().splitlines()[-1])
    assert result["devices_ok"] and result["replicated"]
    assert result["env_steps"] == 72 and result["count"][0] == result["count"][1] == 144  # {s} U {f(s)}, 3 iters
    assert result["episodes"] == result["episodes_1"] > 0  # same episodes ended (resets included)
    assert result["obs_diff"] < 1e-4
    assert result["param_diff"] < 1e-5, result  # gradients averaged over devices == one-device gradient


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
