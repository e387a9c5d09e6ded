"""Observation noise z ~ U(1, N) as a per-env traced level (``info['obs_noise']``): the physics is untouched, every
observation is the noiseless one times a factor in [1, N] with the statistics of U(1, N)."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

NUM_ENVS = 8


@pytest.mark.slow
def test_noise_level_set_after_reset_scales_observations_by_u1n(l1):
    state = l1.reset(jax.random.split(jax.random.PRNGKey(3), NUM_ENVS))
    assert np.all(np.asarray(state.info["obs_noise"]) == 1.0)  # the config default: off
    half = NUM_ENVS // 2
    # envs half.. are exact copies of envs 0..half-1 (same physics and rng), with N = 1.4 instead of 1
    twin = jax.tree.map(lambda x: jnp.concatenate([x[:half], x[:half]]), state)
    twin.info["obs_noise"] = jnp.asarray([1.0] * half + [1.4] * half, jnp.float32)
    _, rec = l1.rollout(twin, l1.zeros())
    qpos = np.asarray(rec["qpos"])
    np.testing.assert_array_equal(qpos[:half], qpos[half:])  # observations do not feed back into the kernel
    clean, noisy = np.asarray(rec["obs"][:half]), np.asarray(rec["obs"][half:])
    sel = np.abs(clean) > 1e-3
    ratio = noisy[sel] / clean[sel]
    assert ratio.min() >= 1.0 - 1e-5 and ratio.max() <= 1.4 + 1e-5
    # U(1, 1.4): mean 1.2, std 0.4 / sqrt(12) = 0.1155 (tens of thousands of samples)
    assert abs(ratio.mean() - 1.2) < 0.01 and abs(ratio.std() - 0.4 / np.sqrt(12)) < 0.01
