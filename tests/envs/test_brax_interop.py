"""Our scenario envs under Brax's own training wrappers and Brax PPO with its default evaluation (issue: Brax's
``EvalWrapper`` adds ``metrics['reward']``, which a ``step`` that rebuilt its metrics dict dropped, breaking the
evaluation scan)."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from brax.envs.wrappers import training as brax_wrappers

from envs import registry


@pytest.mark.slow
@pytest.mark.parametrize("scenario", registry.SCENARIOS)
def test_brax_eval_wrapper_keeps_the_state_structure(scenario):
    """reset -> step under wrap + EvalWrapper keeps the pytree (what Brax's evaluation scan needs); traced only."""
    env = brax_wrappers.EvalWrapper(brax_wrappers.wrap(registry.make_env(scenario), episode_length=20))
    keys = jax.random.split(jax.random.PRNGKey(0), 2)
    state = jax.eval_shape(env.reset, keys)
    assert "reward" in state.metrics  # EvalWrapper's own key
    action = jax.ShapeDtypeStruct((2, env.action_size), np.float32)
    nstate = jax.eval_shape(env.step, state, action)
    assert jax.tree.structure(nstate) == jax.tree.structure(state)
    assert set(nstate.metrics) == set(state.metrics) and set(nstate.info) == set(state.info)


@pytest.mark.slow
def test_brax_ppo_trains_l1():
    """brax.training.agents.ppo.train on l1, tiny sizes, finishes one training epoch with finite losses, and its
    policy acts on our observation. Brax's evaluation is left out (``run_evals=False``): its own program compiles the
    env a second time (about a minute on 2 cores) and checks nothing of our env that
    ``test_brax_eval_wrapper_keeps_the_state_structure`` does not (the eval wrapper's step on every scenario)."""
    from brax.training.agents.ppo import train as brax_ppo

    from experiments.common import brax_compat

    brax_compat.install()  # brax 0.14.2 on jax >= 0.10
    seen, steps = [], []
    make_policy, params, _ = brax_ppo.train(
        environment=registry.make_env("l1", action_repeat=1),  # Brax's step counts are control steps here
        num_timesteps=2 * 8 * 8,
        num_envs=8,
        episode_length=16,
        unroll_length=8,
        batch_size=4,
        num_minibatches=2,
        num_updates_per_batch=1,
        num_evals=1,
        num_eval_envs=8,
        run_evals=False,
        max_devices_per_host=1,
        normalize_observations=True,
        seed=0,
        progress_fn=lambda step, metrics: (seen.append(dict(metrics)), steps.append(step)),
    )
    assert len(seen) == 1 and steps[-1] >= 2 * 8 * 8
    losses = {k: float(v) for k, v in seen[0].items() if k.startswith("training/") and k.endswith("loss")}
    assert "training/policy_loss" in losses and all(np.isfinite(v) for v in losses.values()), seen[0]
    # the trained policy acts on our 38-dim observation with a finite 35-dim action
    action, _ = make_policy(params, deterministic=True)(jnp.zeros(38), jax.random.PRNGKey(0))
    assert action.shape == (35,) and np.isfinite(np.asarray(action)).all()
