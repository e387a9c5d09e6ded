"""Evaluation of a policy on the toy env: MSI of an exactly mirror-symmetric policy is 0, of an asymmetric one not;
the rollout-time symmetry diagnostics of training agree."""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from envs.toy import MirrorPointMass
from ppo import evaluation, normalization
from ppo.config import PPOConfig
from ppo.diagnostics import symmetry_diagnostics
from ppo.trainer import make_train


def _signed_perm_matrix(mirror):
    """M with x @ M == mirror(x)."""
    n = mirror.size
    m = np.zeros((n, n), np.float32)
    m[mirror.perm, np.arange(n)] = mirror.sign
    return m


def symmetric_policy_params(params, symmetry, seed=0):
    """Random actor weights with mu(f(s)) == g(mu(s)) exactly (zero biases, identity normaliser): hidden units in
    mirrored pairs [A, F A], a block-symmetric second layer [[B, C], [C, B]] and an output [D; D G]."""
    rng = np.random.default_rng(seed)
    f, g = _signed_perm_matrix(symmetry.obs), _signed_perm_matrix(symmetry.action)
    p = jax.tree.map(np.asarray, params)
    mean = p["params"]["mean"]
    d_in, h1 = mean["hidden_0"]["kernel"].shape
    h2 = mean["hidden_1"]["kernel"].shape[1]
    a = rng.normal(size=(d_in, h1 // 2)) * 0.7
    b, c = rng.normal(size=(2, h1 // 2, h2 // 2)) * 0.3
    d = rng.normal(size=(h2 // 2, g.shape[0])) * 0.3
    mean["hidden_0"]["kernel"] = np.concatenate([a, f @ a], axis=1)
    mean["hidden_1"]["kernel"] = np.block([[b, c], [c, b]])
    mean["out"]["kernel"] = np.concatenate([d, d @ g], axis=0)
    for layer in mean.values():
        layer["bias"] = np.zeros_like(layer["bias"])
    return jax.tree.map(lambda x: jnp.asarray(x, jnp.float32), p)


@pytest.fixture(scope="module")
def trainer():
    return make_train(
        MirrorPointMass(),
        PPOConfig(
            num_envs=8,
            unroll_length=8,
            num_minibatches=2,
            num_epochs=1,
            episode_length=30,
            total_steps=64,
            init_std=0.5,
        ),
    )


@pytest.mark.slow
def test_msi_zero_for_a_symmetric_policy_positive_for_an_asymmetric_one(trainer):
    state, env_state = trainer.init(0)
    symmetric = symmetric_policy_params(state.params.policy, trainer.symmetry)
    identity = normalization.init(trainer.obs_size)
    evaluate = evaluation.make_evaluator(trainer.raw_env, trainer.networks, 30, 8, trainer.config.obs_clip)
    sym = evaluation.evaluate_episodes(evaluate, symmetric, identity, 8, 8)
    np.testing.assert_allclose(sym["metric/msi_deterministic"], 0.0, atol=1e-5)
    assert np.all(sym["metric/msi_stochastic"] > 0.02)  # independent samples at S and f(S) differ
    broken = jax.tree.map(lambda x: x, symmetric)
    broken["params"]["mean"]["out"]["bias"] = jnp.array([0.0, 0.3, 0.2, -0.1])  # a lateral bias: asymmetric
    asym = evaluation.evaluate_episodes(evaluate, broken, identity, 8, 8)
    assert np.all(asym["metric/msi_deterministic"] > 0.01) and np.mean(asym["metric/msi_deterministic"]) > 0.05
    # the training-time diagnostic on rollout states: 0 for the symmetric policy, > 0 for the broken one
    ctx = dataclasses.replace(trainer.ctx, axis_name=None)
    obs = env_state.obs
    diag = symmetry_diagnostics(ctx, state.params.replace(policy=symmetric), identity, obs)
    assert float(diag["msi"]) < 1e-5 and float(diag["mirror_mse"]) < 1e-10 and float(diag["delta_sigma_sq"]) < 1e-8
    diag = symmetry_diagnostics(ctx, state.params.replace(policy=broken), identity, obs)
    np.testing.assert_allclose(float(diag["mirror_mse"]), np.mean(np.square([0.0, -0.6, 0.3, -0.3])), rtol=1e-3)
    assert float(diag["msi"]) > 0.05
