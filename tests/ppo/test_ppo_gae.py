"""GAE and lambda-returns against an independent numpy reference (the forward view of the lambda-return)."""

import jax.numpy as jnp
import numpy as np
import pytest

from ppo.gae import compute_gae

GAMMA, LAM = 0.9, 0.8


def forward_view_lambda_return(r, v, v_next, term, trunc, gamma, lam):
    """G^lambda_t = (1 - lam) sum_n lam^(n-1) G^(n)_t + lam^(e-t) G^(e-t+1)_t over the segment t..e that ends at the
    first episode end (termination: no bootstrap, truncation: bootstrap V(s'_e)) or at the end of the unroll."""
    T, B = r.shape
    out = np.zeros((T, B))
    for b in range(B):
        for t in range(T):
            e = t
            while e < T - 1 and not (term[e, b] or trunc[e, b]):
                e += 1

            def n_step(n):  # G^(n)_t, 1 <= n <= e - t + 1
                g = sum(gamma**k * r[t + k, b] for k in range(n))
                if t + n - 1 < e:  # bootstrap inside the segment from V(s_{t+n})
                    return g + gamma**n * v[t + n, b]
                return g + gamma**n * (1.0 - term[e, b]) * v_next[e, b]

            m = e - t + 1
            out[t, b] = (1 - lam) * sum(lam ** (n - 1) * n_step(n) for n in range(1, m)) + lam ** (m - 1) * n_step(m)
    return out


@pytest.fixture
def batch():
    rng = np.random.default_rng(0)
    T, B = 7, 4
    r = rng.normal(size=(T, B))
    v = rng.normal(size=(T, B))
    term = np.zeros((T, B))
    trunc = np.zeros((T, B))
    term[2, 1] = 1  # env 1 terminates at t=2
    trunc[3, 2] = 1  # env 2 truncated at t=3 ...
    term[5, 2] = 1  # ... then terminates at t=5
    trunc[6, 3] = 1  # env 3 truncated at the last step
    # V(s'_t): equals V(s_{t+1}) unless the episode ended (then V of the true terminal obs) or t = T-1
    v_next = np.concatenate([v[1:], rng.normal(size=(1, B))])
    ended = (term + trunc) > 0
    v_next = np.where(ended, rng.normal(size=(T, B)), v_next)
    return r, v, v_next, term, trunc


def test_gae_matches_forward_view_lambda_return(batch):
    r, v, v_next, term, trunc = batch
    adv, ret = compute_gae(*(jnp.asarray(x, jnp.float32) for x in batch), GAMMA, LAM)
    expected = forward_view_lambda_return(r, v, v_next, term, trunc, GAMMA, LAM)
    np.testing.assert_allclose(np.asarray(ret), expected, rtol=1e-5, atol=1e-5)
    np.testing.assert_allclose(np.asarray(adv), expected - v, rtol=1e-5, atol=1e-5)


def test_truncation_bootstraps_termination_does_not(batch):
    r, v, v_next, term, trunc = batch
    adv, _ = compute_gae(*(jnp.asarray(x, jnp.float32) for x in batch), GAMMA, 0.0)  # lambda 0: one-step TD error
    adv = np.asarray(adv)
    # termination of env 1 at t=2: r - V(s), no bootstrap
    np.testing.assert_allclose(adv[2, 1], r[2, 1] - v[2, 1], rtol=1e-6)
    # truncation of env 2 at t=3: bootstraps from the TRUE terminal obs' value v_next, not from v[4] (a reset state)
    np.testing.assert_allclose(adv[3, 2], r[3, 2] + GAMMA * v_next[3, 2] - v[3, 2], rtol=1e-6)
    assert abs(v_next[3, 2] - v[4, 2]) > 1e-3
    # the step before an episode end does not see across it: with lambda=1 the advantage at t=1 of env 1 stops at t=2
    adv1, _ = compute_gae(*(jnp.asarray(x, jnp.float32) for x in batch), GAMMA, 1.0)
    np.testing.assert_allclose(np.asarray(adv1)[1, 1], r[1, 1] + GAMMA * r[2, 1] - v[1, 1], rtol=1e-5)
