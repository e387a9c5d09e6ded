"""Mirror maps, shared-mirror normalisation (normalise(f(s)) == f(normalise(s))) and minibatch augmentation counts."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from envs.toy import MirrorPointMass
from ppo import normalization
from ppo.symmetry import Samples, augment_minibatch, make_mirror_map, num_mirrored, symmetry_from_env

SYM = symmetry_from_env(MirrorPointMass())


def test_mirror_map_validation():
    f = make_mirror_map([0, 2, 1], [1, -1, -1])
    x = jnp.arange(6.0).reshape(2, 3)
    np.testing.assert_array_equal(f(f(x)), x)
    np.testing.assert_array_equal(f(x), [[0, -2, -1], [3, -5, -4]])
    with pytest.raises(ValueError, match="involution"):
        make_mirror_map([1, 2, 0], [1, 1, 1])  # a 3-cycle
    with pytest.raises(ValueError, match="involution"):
        make_mirror_map([1, 0], [1, -1])  # swap with mismatched signs: f(f(x)) = -x
    with pytest.raises(ValueError, match="permutation"):
        make_mirror_map([0, 0], [1, 1])


def _obs(seed, n):
    rng = np.random.default_rng(seed)
    # deliberately asymmetric data (offsets, scales) so that unshared statistics would not commute with f
    return jnp.asarray(
        rng.normal(size=(n, 6)) * [1.0, 3.0, 0.5, 2.0, 0.1, 4.0] + [0.5, 1.0, -2.0, 0.3, 1.0, -1.0], jnp.float32
    )


def test_shared_statistics_commute_with_mirror():
    stats = normalization.init(6)
    batches = [_obs(1, 50), _obs(2, 30).reshape(3, 10, 6)]
    for b in batches:
        stats, skipped = normalization.update(stats, b, mirror=SYM.obs)
        assert skipped == 0
    all_obs = np.concatenate([np.asarray(b).reshape(-1, 6) for b in batches])
    both = np.concatenate([all_obs, all_obs[:, SYM.obs.perm] * SYM.obs.sign])  # {s} U {f(s)}
    np.testing.assert_allclose(stats.count, 160)
    np.testing.assert_allclose(stats.mean, both.mean(0), rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(normalization.std(stats, var_eps=0.0), both.std(0), rtol=1e-4)
    s = _obs(3, 40) * 2.0  # fresh states, some beyond the clip
    norm = lambda x: normalization.normalize(stats, x)
    np.testing.assert_array_equal(norm(SYM.obs(s)), SYM.obs(norm(s)))


def test_unshared_statistics_do_not_commute():
    stats, _ = normalization.update(normalization.init(6), _obs(1, 50), mirror=None)
    s = _obs(3, 40)
    diff = normalization.normalize(stats, SYM.obs(s)) - SYM.obs(normalization.normalize(stats, s))
    assert float(jnp.max(jnp.abs(diff))) > 0.1


def test_nonfinite_rows_are_left_out():
    obs = _obs(1, 10).at[3, 2].set(jnp.nan).at[7, 0].set(jnp.inf)
    stats, skipped = normalization.update(normalization.init(6), obs, mirror=SYM.obs)
    assert int(skipped) == 2 and float(stats.count) == 16
    clean = np.delete(np.asarray(obs), [3, 7], axis=0)
    both = np.concatenate([clean, clean[:, SYM.obs.perm] * SYM.obs.sign])
    np.testing.assert_allclose(stats.mean, both.mean(0), rtol=1e-5, atol=1e-6)


def _minibatch(m):
    rng = np.random.default_rng(0)
    return Samples(
        obs=jnp.asarray(rng.normal(size=(m, 6)), jnp.float32),
        action=jnp.asarray(rng.normal(size=(m, 4)), jnp.float32),
        log_prob=jnp.asarray(rng.normal(size=(m,)), jnp.float32),
        advantage=jnp.asarray(rng.normal(size=(m,)), jnp.float32),
        target_value=jnp.asarray(rng.normal(size=(m,)), jnp.float32),
    )


@pytest.mark.parametrize("ratio, k", [(0.0, 0), (1 / 8, 8), (1 / 4, 16), (1 / 2, 32), (1.0, 64)])
def test_augmentation_counts_and_content(ratio, k):
    mb = _minibatch(64)
    assert num_mirrored(64, ratio) == k
    marker = lambda o, a: jnp.full(o.shape[:1], 123.0)  # stands in for the behaviour log-prob
    out = augment_minibatch(mb, num_mirrored(64, ratio), SYM, marker, mirror_logprob="recompute", weight_clip=0.0)
    assert out.size == 64 + k and out.obs.shape == (64 + k, 6) and out.action.shape == (64 + k, 4)
    jax.tree.map(lambda a, b: np.testing.assert_array_equal(a[:64], b), out.replace(weight=None), mb)  # originals
    if k:  # weight_clip 0: the plain augmentation, all weights 1 (k = 0 returns the minibatch as it was)
        np.testing.assert_array_equal(out.weight, np.ones(64 + k))
    np.testing.assert_array_equal(out.obs[64:], SYM.obs(mb.obs[:k]))
    np.testing.assert_array_equal(out.action[64:], SYM.action(mb.action[:k]))
    np.testing.assert_array_equal(out.advantage[64:], mb.advantage[:k])
    np.testing.assert_array_equal(out.target_value[64:], mb.target_value[:k])
    np.testing.assert_array_equal(out.log_prob[64:], 123.0)  # computed, not copied


def test_mirrored_samples_get_the_truncated_importance_weight():
    # w = min(c_w, pi_old(g(A) | f(S)) / pi_old(A | S)): a mirrored pair 2 nats less likely than its original gets
    # e^-2, one 2 nats more likely is truncated at c_w; originals keep weight 1
    mb = _minibatch(8)
    shift = jnp.array([-2.0, 2.0, 0.0, -30.0])
    behaviour = lambda o, a: mb.log_prob[:4] + shift
    out = augment_minibatch(mb, 4, SYM, behaviour, weight_clip=1.0, mirror_logprob="copy")
    np.testing.assert_allclose(out.weight, [1.0] * 8 + [np.exp(-2.0), 1.0, 1.0, np.exp(-30.0)], rtol=1e-5)
    out = augment_minibatch(mb, 4, SYM, behaviour, weight_clip=3.0, mirror_logprob="copy")
    np.testing.assert_allclose(out.weight[8:], [np.exp(-2.0), 3.0, 1.0, np.exp(-30.0)], rtol=1e-5)
    with pytest.raises(ValueError, match="weight_clip"):
        augment_minibatch(mb, 4, SYM, behaviour, weight_clip=-1.0, mirror_logprob="copy")


def test_num_mirrored_rejects_bad_ratio():
    with pytest.raises(ValueError):
        num_mirrored(64, 1.5)


def test_msi_hand_computed_and_zero_for_mirrored_actions():
    from ppo.symmetry import mirror_symmetry_index, mirrored_residuals

    # |0| + |-0.4| + |0.3| = 0.7 over 0.5 (0.6 + 0.3) = 0.45
    np.testing.assert_allclose(
        mirror_symmetry_index(jnp.array([0.1, -0.2, 0.3]), jnp.array([0.1, 0.2, 0.0])), 0.7 / 0.45, rtol=1e-6
    )
    np.testing.assert_allclose(mirror_symmetry_index(jnp.zeros(3), jnp.zeros(3)), 0.0)  # no residuals: symmetric
    np.testing.assert_allclose(mirror_symmetry_index(jnp.array([1.0, 0.0]), jnp.array([0.0, 1.0])), 2.0)  # maximum
    # a policy whose action at f(S) is g(action at S) is symmetric: delta' == delta
    a = jnp.array([[0.3, -0.5, 0.9, 2.0]])  # the last entry beyond the clip: clipped before scaling
    scale = np.array([0.1, 0.2, 0.3, 0.4], np.float32)
    d, mirrored = mirrored_residuals(a, SYM.action(a), SYM.action, scale)
    np.testing.assert_allclose(d, [[0.03, -0.1, 0.27, 0.4]], rtol=1e-6)
    np.testing.assert_allclose(mirrored, d, rtol=1e-6)
    np.testing.assert_allclose(mirror_symmetry_index(d, mirrored), [0.0], atol=1e-7)
    # the same action at S and f(S) (a state-blind policy with a lateral component) is not: g(a) = [0.3, 0.5, 2, 0.9]
    # gives delta' = [0.03, 0.1, 0.3, 0.36]; |difference| 0 + 0.2 + 0.03 + 0.04 over 0.5 (0.8 + 0.79)
    d, mirrored = mirrored_residuals(a, a, SYM.action, scale)
    np.testing.assert_allclose(mirrored, [[0.03, 0.1, 0.3, 0.36]], rtol=1e-6)
    np.testing.assert_allclose(mirror_symmetry_index(d, mirrored), [0.27 / 0.795], rtol=1e-5)


def test_copy_keeps_the_originals_log_prob_and_recompute_does_not():
    mb = _minibatch(8)
    behaviour = lambda o, a: jnp.full(o.shape[:1], -7.0)
    out = augment_minibatch(mb, 4, SYM, behaviour, mirror_logprob="copy", weight_clip=0.0)
    np.testing.assert_array_equal(out.log_prob[8:], mb.log_prob[:4])
    out = augment_minibatch(mb, 4, SYM, behaviour, mirror_logprob="recompute", weight_clip=0.0)
    np.testing.assert_array_equal(out.log_prob[8:], [-7.0] * 4)
    # the weight is the recomputed density over the original's whichever old log-prob the ratio uses
    out = augment_minibatch(mb, 4, SYM, behaviour, weight_clip=1.0, mirror_logprob="copy")
    np.testing.assert_allclose(out.weight[8:], np.minimum(1.0, np.exp(-7.0 - np.asarray(mb.log_prob[:4]))), rtol=1e-5)
