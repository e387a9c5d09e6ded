"""Episode / auto-reset wrappers: true terminal obs kept, truncation vs termination, episode totals at the end."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from envs.toy import MirrorPointMass
from envs.wrappers import EpisodeWrapper, wrap_for_training

CAP = 30


OWN = ("terminal_obs", "reset_key", "reset_pool", "pool_age")  # AutoResetWrapper's info keys
MODES = pytest.mark.parametrize("refresh", [16, 0], ids=["pool16", "on_demand"])


def _run(num_envs, steps, policy, refresh=16):
    """Steps ``num_envs`` wrapped envs with ``policy(t, obs [B, 6]) -> [B, 4]``; returns (state, reached, new)."""
    raw = MirrorPointMass()
    env = wrap_for_training(raw, CAP, refresh)
    inner = jax.vmap(EpisodeWrapper(raw, CAP).step)  # what the step reaches before any reset
    keys = jax.vmap(lambda i: jax.random.fold_in(jax.random.PRNGKey(7), i))(jnp.arange(num_envs))
    state = env.reset(keys)
    step, inner_step = jax.jit(env.step), jax.jit(inner)
    out = []
    for t in range(steps):
        a = policy(t, state.obs)
        strip = state.replace(info={k: v for k, v in state.info.items() if k not in OWN})
        reached = inner_step(strip, a)
        nstate = step(state, a)
        out.append((state, reached, jax.device_get(nstate)))
        state = nstate
    return out


@pytest.mark.slow
@MODES
def test_auto_reset_keeps_true_terminal_obs(refresh):
    def policy(t, obs):
        # envs 0, 1 thrust out of the arena (terminations); envs 2, 3 are stabilised by a PD law (truncations)
        pd = jnp.clip(jnp.stack([-2 * obs[:, 0] - obs[:, 2], -2 * obs[:, 1] - obs[:, 3]], axis=-1), -1, 1)
        a = jnp.concatenate([pd, jnp.zeros((obs.shape[0], 2))], axis=-1)
        return a.at[0].set(jnp.array([1.0, 0, 0, 0])).at[1].set(jnp.array([0, -1.0, 0, 0]))

    trace = _run(4, 65, policy, refresh)
    saw = {"termination": 0, "truncation": 0}
    lengths = np.zeros(4)
    returns = np.zeros(4)
    for _prev, reached, new in trace:
        done = new.done > 0
        lengths += 1
        returns += np.asarray(reached.reward)
        # the transition's true next obs is what the step reached, whether or not the env was then reset
        np.testing.assert_allclose(new.info["terminal_obs"], reached.obs, rtol=1e-6)
        np.testing.assert_array_equal(new.obs[~done], new.info["terminal_obs"][~done])
        for b in np.flatnonzero(done):
            assert not np.allclose(new.obs[b], new.info["terminal_obs"][b])  # obs is the fresh reset obs
            assert np.all(np.abs(new.obs[b][:2]) <= 0.3) and new.info["steps"][b] == 0
            trunc = new.info["truncation"][b]
            saw["truncation" if trunc else "termination"] += 1
            if trunc:
                assert lengths[b] == CAP and np.all(np.abs(new.info["terminal_obs"][b][:2]) <= 1.0)
            else:
                assert np.any(np.abs(new.info["terminal_obs"][b][:2]) > 1.0)  # it really left the arena
            totals = new.info["episode_metrics"]
            assert totals["length"][b] == lengths[b]
            np.testing.assert_allclose(totals["return"][b], returns[b], rtol=1e-5)
            lengths[b], returns[b] = 0, 0
        np.testing.assert_array_equal(new.info["truncation"][~done], 0)
    assert saw["termination"] >= 4 and saw["truncation"] >= 4, saw


@pytest.mark.slow
@MODES
def test_env_trajectory_does_not_depend_on_batch(refresh):
    rng = np.random.default_rng(0)
    actions = jnp.asarray(rng.uniform(-1, 1, size=(40, 4, 4)), jnp.float32)
    big = _run(4, 40, lambda t, obs: actions[t, : obs.shape[0]], refresh)
    small = _run(2, 40, lambda t, obs: actions[t, :2], refresh)
    assert sum(int(np.sum(new.done[:2])) for _, _, new in big) >= 2  # resets happened
    for (_, _, a), (_, _, b) in zip(big, small):
        np.testing.assert_array_equal(a.obs[:2], b.obs)


def test_reset_pool_is_taken_by_done_envs_and_redrawn_every_n_steps():
    n = 5
    trace = _run(4, 23, lambda t, obs: jnp.tile(jnp.array([1.0, 0, 0, 0]), (obs.shape[0], 1)), n)  # all leave
    redrawn = []
    for t, (prev, _, new) in enumerate(trace):
        pool_prev, pool_new = prev.info["reset_pool"].obs, new.info["reset_pool"].obs
        for b in np.flatnonzero(new.done > 0):  # a done env starts from the pool entry it held before the step
            np.testing.assert_array_equal(new.obs[b], pool_prev[b])
        redrawn.append(not np.array_equal(pool_prev, pool_new))
        assert new.info["pool_age"][0] == (t + 1) % n
    assert sum(np.sum(new.done) for _, _, new in trace) >= 4  # episodes did end
    assert redrawn == [(t + 1) % n == 0 for t in range(len(trace))]


def test_refresh_every_rejects_negative():
    with pytest.raises(ValueError, match="reset_refresh must be >= 0"):
        wrap_for_training(MirrorPointMass(), CAP, -1)
