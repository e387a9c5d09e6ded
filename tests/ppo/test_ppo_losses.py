"""The clipped surrogate on a hand-computed case, and the Gaussian log-prob / entropy."""

import math

import jax
import jax.numpy as jnp
import numpy as np

from ppo import networks as nets
from ppo.losses import clipped_surrogate


def test_clipped_surrogate_hand_computed():
    # eps = 0.2, old log-probs 0, ratios r = [1.5, 0.5, 1.1, 0.7], advantages A = [1, 1, -2, -1]
    #   min(r A, clip(r, 0.8, 1.2) A) = [min(1.5, 1.2), min(0.5, 0.8), min(-2.2, -2.2), min(-0.7, -0.8)]
    #                                 = [1.2, 0.5, -2.2, -0.8]  -> mean -0.325 -> loss +0.325
    # clip fraction: |r - 1| > 0.2 for 1.5, 0.5, 0.7 -> 3/4
    # approx KL mean((r - 1) - log r) = (0.0945349 + 0.1931472 + 0.0046898 + 0.0566749) / 4 = 0.0872617
    ratios = jnp.array([1.5, 0.5, 1.1, 0.7])
    adv = jnp.array([1.0, 1.0, -2.0, -1.0])
    loss, diag = clipped_surrogate(jnp.log(ratios), jnp.zeros(4), adv, 0.2)
    np.testing.assert_allclose(loss, 0.325, rtol=1e-6)
    np.testing.assert_allclose(diag["clip_frac"], 0.75)
    np.testing.assert_allclose(diag["approx_kl"], 0.0872617, rtol=1e-5)
    # gradient w.r.t. log-probs: zero where the clipped branch is the minimum (samples 0 and 3),
    # -r A / M where the unclipped one is (sample 1: -0.5 * 1 / 4)
    grad = jax.grad(lambda lp: clipped_surrogate(lp, jnp.zeros(4), adv, 0.2)[0])(jnp.log(ratios))
    np.testing.assert_allclose(np.asarray(grad)[[0, 1, 3]], [0.0, -0.125, 0.0], atol=1e-7)


def test_gaussian_log_prob_and_entropy():
    mean = jnp.array([0.1, -0.3])
    log_std = jnp.log(jnp.array([0.5, 2.0]))
    x = jnp.array([0.6, 1.7])
    # N(0.6; 0.1, 0.5) * N(1.7; -0.3, 2): z = (1, 1) -> log p = -1 - log(0.5) - log(2) - log(2 pi)
    expected = -1.0 - math.log(0.5) - math.log(2.0) - math.log(2 * math.pi)
    np.testing.assert_allclose(nets.gaussian_log_prob(x, mean, log_std), expected, rtol=1e-6)
    np.testing.assert_allclose(
        nets.gaussian_entropy(log_std), math.log(0.5 * 2.0) + math.log(2 * math.pi * math.e), rtol=1e-6
    )


def test_dual_clip_bounds_negative_advantages_hand_computed():
    # ratios r = [4, 2, 0.5, 4], A = [-1, -1, -1, +1], eps 0.2, c = 3
    #   plain:  min(rA, clip(r) A) = [-4, -2, -0.8, 1.2]
    #   dual:   max(., c A) where A < 0 = [-3, -2, -0.8, 1.2]   -> loss -mean = (3 + 2 + 0.8 - 1.2) / 4 = 1.15
    ratios = jnp.array([4.0, 2.0, 0.5, 4.0])
    adv = jnp.array([-1.0, -1.0, -1.0, 1.0])
    plain, _ = clipped_surrogate(jnp.log(ratios), jnp.zeros(4), adv, 0.2)
    np.testing.assert_allclose(plain, (4 + 2 + 0.8 - 1.2) / 4, rtol=1e-6)
    dual = lambda lp: clipped_surrogate(lp, jnp.zeros(4), adv, 0.2, dual_clip=3.0)[0]
    np.testing.assert_allclose(dual(jnp.log(ratios)), 1.15, rtol=1e-6)
    # the dual-clipped sample (r = 4 > c, A < 0) carries no gradient; r = 2 keeps -r A / M = 0.5
    np.testing.assert_allclose(np.asarray(jax.grad(dual)(jnp.log(ratios))), [0.0, 0.5, 0.0, 0.0], atol=1e-7)


def test_extreme_log_ratio_stays_finite_and_mirrored_diagnostics():
    # a mirrored sample whose log-ratio is +-1000 (exp overflows float32) neither makes the loss nor its gradient
    # non-finite; the *_mirrored diagnostics cover the samples past num_original only, the plain ones the originals
    log_prob = jnp.array([0.0, 0.1, 1000.0, -1000.0])
    adv = jnp.array([1.0, -1.0, -1.0, 1.0])
    fn = lambda lp: clipped_surrogate(lp, jnp.zeros(4), adv, 0.2, dual_clip=3.0, num_original=2)
    (loss, diag), grad = jax.value_and_grad(fn, has_aux=True)(log_prob)
    assert np.isfinite(loss) and np.all(np.isfinite(grad))
    assert np.all(np.isfinite([v for v in diag.values()]))
    np.testing.assert_allclose(diag["clip_frac_mirrored"], 1.0)
    np.testing.assert_allclose(diag["clip_frac"], 0.0)  # originals: ratios 1 and e^0.1, inside [0.8, 1.2]
    np.testing.assert_allclose(diag["approx_kl"], (np.expm1(0.1) - 0.1) / 2, rtol=1e-5)
    # clamped at |log r| = 20: ((e^20 - 1 - 20) + (e^-20 - 1 + 20)) / 2 = 2.4e8, against 0.0026 for the originals
    np.testing.assert_allclose(diag["approx_kl_mirrored"], (np.expm1(20.0) - 20 + np.expm1(-20.0) + 20) / 2, rtol=1e-4)
    assert "approx_kl_mirrored" not in clipped_surrogate(log_prob, jnp.zeros(4), adv, 0.2)[1]


def test_dual_clip_rejects_values_not_above_one():
    with np.testing.assert_raises(ValueError):
        clipped_surrogate(jnp.zeros(2), jnp.zeros(2), jnp.ones(2), 0.2, dual_clip=0.5)


def test_sample_weights_scale_the_surrogate():
    # weights [1, 0.5, 0] on s = [1.2, 0.5, -2.2] (the hand-computed case above): loss -(1.2 + 0.25 + 0) / 3
    ratios = jnp.array([1.5, 0.5, 1.1])
    adv = jnp.array([1.0, 1.0, -2.0])
    loss, diag = clipped_surrogate(
        jnp.log(ratios), jnp.zeros(3), adv, 0.2, num_original=1, weight=jnp.array([1.0, 0.5, 0.0])
    )
    np.testing.assert_allclose(loss, -(1.2 + 0.25) / 3, rtol=1e-6)
    np.testing.assert_allclose(diag["weight_mirrored"], 0.25)


def test_mirror_loss_zero_for_symmetric_means_and_no_gradient_through_target():
    from envs.toy import MirrorPointMass
    from ppo.losses import mirror_loss
    from ppo.symmetry import symmetry_from_env

    g = symmetry_from_env(MirrorPointMass()).action
    mu = jnp.array([[0.2, -0.4, 0.1, 0.7], [0.0, 0.3, -0.5, 0.2], [9.0, 9.0, 9.0, 9.0]])  # 2 originals + ...
    symmetric = jnp.concatenate([mu[:2], g(mu[:1])])  # n = 2 originals, k = 1 mirror of row 0: mu(f(S)) = g(mu(S))
    assert float(mirror_loss(symmetric, 2, g)) == 0.0
    # hand-computed: the mirrored row [0.2, 0.4, 0.7, 0.1] + e against the target g(mu_0): ||e||^2
    e = jnp.array([0.1, 0.0, -0.2, 0.3])
    off = symmetric.at[2].add(e)
    np.testing.assert_allclose(mirror_loss(off, 2, g), 0.14, rtol=1e-6)
    grad = jax.grad(lambda m: mirror_loss(m, 2, g))(off)
    np.testing.assert_allclose(grad[:2], 0.0)  # the target mu(S) is held fixed
    np.testing.assert_allclose(grad[2], 2 * e, rtol=1e-6)


def test_gradient_fraction_counts_the_samples_whose_term_follows_the_ratio():
    # eps 0.2, c 3. ratios and advantages, with whether d term / d log-prob != 0:
    #   r 1.5, A +1: clipped at 1.2 -> no | r 0.5, A +1: min picks r A -> yes (clip_frac counts it as clipped)
    #   r 1.1, A -2: inside -> yes        | r 0.7, A -1: min picks 0.8 A -> no
    #   r 2.0, A -1: r A, below c -> yes  | r 4.0, A -1: past the dual clip -> no
    #   log r = 25, A +1 and log r = -25, A -1: at the clamp -> no
    log_ratio = jnp.log(jnp.array([1.5, 0.5, 1.1, 0.7, 2.0, 4.0, 1.0, 1.0])) + jnp.array([0.0] * 6 + [25.0, -25.0])
    adv = jnp.array([1.0, 1.0, -2.0, -1.0, -1.0, -1.0, 1.0, -1.0])
    expected = np.array([0, 1, 1, 0, 1, 0, 0, 0], bool)
    fn = lambda lp: clipped_surrogate(lp, jnp.zeros(8), adv, 0.2, dual_clip=3.0, num_original=4)
    (_, diag), grad = jax.value_and_grad(fn, has_aux=True)(log_ratio)
    np.testing.assert_array_equal(np.asarray(grad) != 0.0, expected)  # the definition is the gradient's own
    np.testing.assert_allclose(diag["grad_frac"], 2 / 4)
    np.testing.assert_allclose(diag["grad_frac_mirrored"], 1 / 4)
    # the weight: r of each gradient-carrying sample, 0 elsewhere: (0.5 + 1.1) / 4 and 2.0 / 4
    np.testing.assert_allclose(diag["grad_weight"], (0.5 + 1.1) / 4, rtol=1e-6)
    np.testing.assert_allclose(diag["grad_weight_mirrored"], 2.0 / 4, rtol=1e-6)
    # a mirrored sample far below the policy (log r = -15, Ad > 0) carries gradient in name only
    far = clipped_surrogate(jnp.array([0.0, -15.0]), jnp.zeros(2), jnp.ones(2), 0.2, num_original=1)[1]
    assert float(far["grad_frac_mirrored"]) == 1.0 and float(far["grad_weight_mirrored"]) < 1e-6
