"""The learning knobs and diagnostics: rsl_rl's adaptive-KL rule, PopArt value normalisation (invariance to the
reward's scale), the per-group initial std, explained variance, and pushes per finished episode."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from brax.envs.base import State

from envs import pushes
from envs.toy import MirrorPointMass
from ppo import logger, rollout, value_norm
from ppo.config import PPOConfig
from ppo.diagnostics import explained_variance
from ppo.networks import from_config, initial_std
from ppo.optimizer import adaptive_learning_rate
from ppo.trainer import make_train

SMALL = dict(num_envs=8, unroll_length=8, num_minibatches=2, num_epochs=2, episode_length=20, total_steps=8 * 8 * 4)


def test_adaptive_rule_three_cases_and_bounds():
    lr, kl = jnp.float32(1e-3), 0.01
    np.testing.assert_allclose(adaptive_learning_rate(lr, jnp.float32(0.05), kl), 1e-3 / 1.5, rtol=1e-6)  # KL > 2x
    np.testing.assert_allclose(adaptive_learning_rate(lr, jnp.float32(0.001), kl), 1.5e-3, rtol=1e-6)  # KL < 1/2
    np.testing.assert_allclose(adaptive_learning_rate(lr, jnp.float32(0.012), kl), 1e-3, rtol=1e-6)  # in the band
    np.testing.assert_allclose(adaptive_learning_rate(lr, jnp.float32(0.0), kl), 1e-3, rtol=1e-6)  # no KL measured
    np.testing.assert_allclose(adaptive_learning_rate(jnp.float32(9e-3), jnp.float32(1e-4), kl), 1e-2, rtol=1e-6)
    np.testing.assert_allclose(adaptive_learning_rate(jnp.float32(1.2e-5), jnp.float32(1.0), kl), 1e-5, rtol=1e-6)


@pytest.mark.slow
def test_adaptive_schedule_drives_the_training_learning_rate():
    """With a desired KL far above any step's KL every update but the first (KL 0 at the behaviour params) raises
    the rate by 1.5; with a tiny one every such update lowers it."""
    env = MirrorPointMass()
    lrs, means = {}, {}
    for desired in (1e3, 1e-12):
        cfg = PPOConfig(**SMALL, lr_schedule="adaptive", learning_rate=1e-4, desired_kl=desired)
        trainer = make_train(env, cfg)
        s, e = trainer.init(0)
        _, _, m = trainer.train(s, e, 1)
        lrs[desired] = float(np.asarray(m["learning_rate"]).reshape(-1)[0])
        means[desired] = float(np.asarray(m["learning_rate_mean"]).reshape(-1)[0])
    updates = SMALL["num_epochs"] * SMALL["num_minibatches"]
    # the mean of the rates the steps used lies between the first (1e-4 or a step of it) and the last
    assert 1e-4 < means[1e3] < lrs[1e3] and lrs[1e-12] < means[1e-12] < 1e-4
    assert lrs[1e3] == pytest.approx(1e-4 * 1.5 ** (updates - 1), rel=1e-5) or lrs[1e3] == pytest.approx(
        1e-4 * 1.5**updates, rel=1e-5
    )
    assert lrs[1e-12] < 1e-4 / 1.5 ** (updates - 2)


@pytest.mark.slow
def test_value_learning_rate_gives_the_critic_its_own_adam():
    """value_learning_rate > 0: the critic's first Adam step is that rate and stays so when the adaptive rule sets the
    policy's; in a training iteration the actor's updates are those of the shared-rate optimiser, the critic's not."""
    from ppo.networks import AgentParams
    from ppo.optimizer import current_learning_rate, make_optimizer, with_learning_rate

    params = AgentParams(policy={"w": jnp.zeros(3)}, value={"w": jnp.zeros(2)})
    grads = AgentParams(policy={"w": jnp.full(3, 0.1)}, value={"w": jnp.full(2, 0.1)})
    opt = make_optimizer(PPOConfig(**SMALL, learning_rate=1e-4, value_learning_rate=1e-3))
    state = with_learning_rate(opt.init(params), 5e-5)
    updates, state = opt.update(grads, state, params)
    np.testing.assert_allclose(updates.policy["w"], -5e-5, rtol=1e-3)  # Adam's first step: -lr * sign(g)
    np.testing.assert_allclose(updates.value["w"], -1e-3, rtol=1e-3)
    assert float(current_learning_rate(state)) == pytest.approx(5e-5)

    runs = {v: _train_toy(1, learning_rate=1e-4, value_learning_rate=v) for v in (0.0, 1e-2)}
    for x, y in zip(jax.tree.leaves(runs[0.0].params.policy), jax.tree.leaves(runs[1e-2].params.policy)):
        np.testing.assert_allclose(x, y, rtol=1e-5, atol=1e-7)
    diff = [
        float(np.max(np.abs(x - y)))
        for x, y in zip(jax.tree.leaves(runs[0.0].params.value), jax.tree.leaves(runs[1e-2].params.value))
    ]
    assert max(diff) > 1e-3


def _train_toy(n: int, **kw):
    trainer = make_train(MirrorPointMass(), PPOConfig(**{**SMALL, "total_steps": 8 * 8 * n}, **kw))
    s, e = trainer.init(3)
    s, _, _ = trainer.train(s, e, n)
    return jax.device_get(s)


@pytest.mark.slow
def test_value_normalisation_makes_training_invariant_to_the_reward_scale():
    """PopArt: rewards x 4 (exact in floating point) give the same updates of actor and critic and statistics x 4;
    without it the same change of scale changes the updates."""
    runs = {
        (norm, c): _train_toy(3, normalize_value=norm, reward_scaling=c) for norm in (True, False) for c in (1.0, 4.0)
    }
    a, b = runs[(True, 1.0)], runs[(True, 4.0)]
    for x, y in zip(jax.tree.leaves(a.params), jax.tree.leaves(b.params)):
        np.testing.assert_allclose(x, y, rtol=1e-4, atol=1e-6)
    mu_a, sigma_a = value_norm.mean_std(a.value_stats)
    mu_b, sigma_b = value_norm.mean_std(b.value_stats)
    np.testing.assert_allclose([mu_b, sigma_b], [4 * mu_a, 4 * sigma_a], rtol=1e-4)
    assert float(sigma_a) > 0
    diff = max(
        float(np.max(np.abs(x - y)))
        for x, y in zip(
            jax.tree.leaves(runs[(False, 1.0)].params.policy), jax.tree.leaves(runs[(False, 4.0)].params.policy)
        )
    )
    assert diff > 1e-4


@pytest.mark.slow
def test_popart_preserves_the_critics_outputs():
    net = from_config(PPOConfig(tie_log_std=False), 2, None).value
    params = net.init(jax.random.PRNGKey(0), jnp.zeros((1, 3)))
    obs = jax.random.normal(jax.random.PRNGKey(1), (16, 3))
    old = value_norm.update(value_norm.init(), jnp.array([1.0, 3.0, 5.0]))
    new = value_norm.update(old, jnp.array([40.0, 60.0, 80.0]))
    before = value_norm.denormalize(old, net.apply(params, obs))
    after = value_norm.denormalize(new, net.apply(value_norm.preserve_outputs(params, old, new), obs))
    np.testing.assert_allclose(after, before, rtol=1e-5, atol=1e-5)
    mu, sigma = value_norm.mean_std(old)  # the first batch's own statistics (debiased)
    np.testing.assert_allclose([mu, sigma], [3.0, np.std([1.0, 3.0, 5.0])], rtol=1e-5)


def test_initial_std_per_group():
    groups = {"legs": np.arange(0, 3), "params": np.arange(3, 5)}
    cfg = PPOConfig(init_std=0.2, init_std_params=0.4, min_std=0.05, tie_log_std=False)
    assert initial_std(cfg, 5, groups) == pytest.approx((0.2, 0.2, 0.2, 0.4, 0.4))
    assert initial_std(cfg, 5, {}) == pytest.approx((0.2,) * 5)  # an env without kernel parameters
    assert initial_std(PPOConfig(init_std=0.3, tie_log_std=False), 5, groups) == pytest.approx((0.3,) * 5)
    nets = from_config(cfg, 5, None, groups)
    params = nets.policy.init(jax.random.PRNGKey(0), jnp.zeros((1, 4)))
    _, log_std = nets.policy.apply(params, jnp.zeros((1, 4)))
    np.testing.assert_allclose(np.exp(log_std[0]), [0.2, 0.2, 0.2, 0.4, 0.4], rtol=1e-6)
    with pytest.raises(ValueError, match="init_std_params"):
        PPOConfig(init_std=0.5, init_std_params=0.05, min_std=0.1)


def test_explained_variance():
    g = jnp.array([1.0, 2.0, 4.0, 8.0])
    assert float(explained_variance(g, g, None)) == pytest.approx(1.0)
    assert float(explained_variance(jnp.full(4, jnp.mean(g)), g, None)) == pytest.approx(0.0, abs=1e-6)
    assert float(explained_variance(g + 1.0, g, None)) == pytest.approx(1.0)  # an offset is not variance


def test_pushes_per_finished_episode_the_pushed_fraction_and_the_fall_rate_per_push():
    """Three envs: two end (2 pushes, the second felling it, and 0 pushes, cut by the length cap), one runs on with 5:
    1 push per finished episode, half pushed, 1 fall in 2 pushes, half of them truncated."""
    totals = {
        "return": jnp.array([10.0, 5.0, 50.0]),
        "length": jnp.array([100.0, 50.0, 500.0]),
        "pushes": jnp.array([2.0, 0.0, 5.0]),
        "push_falls": jnp.array([1.0, 0.0, 0.0]),
        "pushes_front": jnp.array([1.0, 0.0, 5.0]),
        "push_falls_front": jnp.array([1.0, 0.0, 0.0]),
        "pushes_back": jnp.array([1.0, 0.0, 0.0]),
        "push_falls_back": jnp.array([0.0, 0.0, 0.0]),
        "pushes_left": jnp.array([0.0, 0.0, 0.0]),
        "push_falls_left": jnp.array([0.0, 0.0, 0.0]),
    }
    state = State(
        pipeline_state=None,
        obs=jnp.zeros((3, 1)),
        reward=jnp.zeros(3),
        done=jnp.array([1.0, 1.0, 0.0]),
        info={"episode_metrics": totals, "truncation": jnp.array([0.0, 1.0, 0.0])},
    )
    out = rollout.episode_summary(state, pushes.EVENT_METRICS)
    assert float(out["count/pushes"]) == 2.0 and float(out["any/pushes"]) == 1.0
    metrics = {f"episode/{k}": np.asarray(v)[None] for k, v in out.items()}
    metrics.update(
        {
            k: np.zeros(1)
            for k in (
                "iteration",
                "env_steps",
                "learning_rate",
                "nan_skips",
                "obs_nonfinite",
                "minibatch_samples",
                *logger._MEAN_KEYS,
            )
        }
    )
    row = logger.summarize_chunk(metrics, 1.0, 10, 0.005)
    assert row["pushes_per_episode"] == pytest.approx(1.0)
    assert row["pushes_any_frac"] == pytest.approx(0.5)
    assert row["truncated_frac"] == pytest.approx(0.5)
    assert row["fall_rate_per_push"] == pytest.approx(0.5)
    assert row["fall_rate_per_push_front"] == pytest.approx(1.0) and row["fall_rate_per_push_back"] == 0.0
    assert "fall_rate_per_push_left" not in row  # no push of that bin in a finished episode
