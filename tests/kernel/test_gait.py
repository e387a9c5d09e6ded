"""The gait kernel's step (kernel/gait.py): vmap = loop, a single trace, mirror symmetry, parameter ranges."""

from __future__ import annotations

import pathlib
import re

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import kernel
from kernel import coman

N_BATCH = 1024
N_LOOP = 32


def _random_inputs(key, n, make_sensors):
    """n random (params in the policy ranges, states at random phases/sides, perturbed sensors)."""
    k = jax.random.split(key, 8)
    action = jax.random.uniform(k[0], (n, kernel.num_modulated()), minval=-1.0, maxval=1.0)
    params = kernel.params_from_action(action)
    base = make_sensors()
    sensors = kernel.Sensors(
        torso_rpy=base.torso_rpy + 0.05 * jax.random.normal(k[1], (n, 3)),
        torso_gyro=base.torso_gyro + 0.3 * jax.random.normal(k[2], (n, 3)),
        com_pos=base.com_pos + 0.02 * jax.random.normal(k[3], (n, 3)),
        com_vel=base.com_vel + 0.1 * jax.random.normal(k[4], (n, 3)),
        foot_pos=base.foot_pos + 0.01 * jax.random.normal(k[5], (n, 2, 3)),
        foot_force=jnp.broadcast_to(base.foot_force, (n, 2)),
        joint_pos=base.joint_pos + 0.02 * jax.random.normal(k[6], (n, 23)),
    )
    phase = jax.random.uniform(k[7], (n,))
    left = jax.random.bernoulli(k[0], 0.5, (n,))
    state = jax.vmap(
        lambda s, p, left_first, pr: kernel.init_state(s, phase=p, first_swing_left=left_first, params=pr)
    )(sensors, phase, left, params)
    return params, state, sensors


def _index(tree, i):
    return jax.tree.map(lambda x: x[i], tree)


@pytest.mark.slow
def test_vmap_equals_python_loop(jit_step, make_sensors):
    params, state, sensors = _random_inputs(jax.random.PRNGKey(0), N_BATCH, make_sensors)
    vstep = jax.jit(jax.vmap(kernel.step))
    # two steps, so that the state update is compared too
    q_b, s_b = vstep(params, state, sensors)
    q_b2, s_b2 = vstep(params, s_b, sensors)
    for i in np.linspace(0, N_BATCH - 1, N_LOOP).astype(int):
        p_i, s_i, x_i = _index(params, i), _index(state, i), _index(sensors, i)
        q_i, s_i = jit_step(p_i, s_i, x_i)
        q_i2, s_i2 = jit_step(p_i, s_i, x_i)
        np.testing.assert_allclose(np.asarray(q_i), np.asarray(q_b[i]), atol=2e-5)
        np.testing.assert_allclose(np.asarray(q_i2), np.asarray(q_b2[i]), atol=2e-5)
        for a, b in zip(jax.tree.leaves(s_i2), jax.tree.leaves(_index(s_b2, i))):
            np.testing.assert_allclose(np.asarray(a), np.asarray(b), atol=2e-5)
    assert np.all(np.isfinite(np.asarray(q_b)))


def test_jit_traces_once_per_shape(make_sensors):
    traces = []

    def counted(params, state, sensors):
        traces.append(1)
        return kernel.step(params, state, sensors)

    f = jax.jit(counted)
    params, sensors = kernel.default_params(), make_sensors()
    state = kernel.init_state(sensors)
    for i in range(5):  # the output state feeds back without retracing; new values do not retrace either
        q, state = f(params._replace(step_time=jnp.asarray(0.3 + 0.01 * i, jnp.float32)), state, sensors)
    assert len(traces) == 1
    f(params, kernel.init_state(), sensors)  # an un-anchored state has the same avals
    assert len(traces) == 1
    out = jax.eval_shape(kernel.step, params, state, sensors)[1]
    for a, b in zip(jax.tree.leaves(state), jax.tree.leaves(out)):
        assert (a.shape, a.dtype, jax.typeof(a).weak_type) == (b.shape, b.dtype, b.weak_type)


def _mirror_sensors(s: kernel.Sensors) -> kernel.Sensors:
    flip3 = jnp.asarray([1.0, -1.0, 1.0])
    return kernel.Sensors(
        torso_rpy=s.torso_rpy * jnp.asarray([-1.0, 1.0, -1.0]),
        torso_gyro=s.torso_gyro * jnp.asarray([-1.0, 1.0, -1.0]),  # angular velocity is a pseudo-vector
        com_pos=s.com_pos * flip3,
        com_vel=s.com_vel * flip3,
        foot_pos=s.foot_pos[..., ::-1, :] * flip3,
        foot_force=s.foot_force[..., ::-1],
        joint_pos=kernel.mirror_joints(s.joint_pos),
    )


@pytest.mark.slow
def test_mirrored_state_gives_mirrored_targets(make_sensors):
    params, state, sensors = _random_inputs(jax.random.PRNGKey(1), 64, make_sensors)
    run = jax.jit(jax.vmap(lambda p, s, x: kernel.step(p, s, x)))
    q, s1 = run(params, state, sensors)
    qm, s1m = run(
        jax.vmap(kernel.mirror_params)(params), jax.vmap(kernel.mirror_state)(state), jax.vmap(_mirror_sensors)(sensors)
    )
    np.testing.assert_allclose(np.asarray(qm), np.asarray(kernel.mirror_joints(q)), atol=2e-5)
    for a, b in zip(jax.tree.leaves(s1m), jax.tree.leaves(jax.vmap(kernel.mirror_state)(s1))):
        np.testing.assert_allclose(np.asarray(a), np.asarray(b), atol=2e-5)
    # mirroring twice is the identity
    twice = kernel.mirror_state(kernel.mirror_state(_index(state, 0)))
    for a, b in zip(jax.tree.leaves(twice), jax.tree.leaves(_index(state, 0))):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
    # the mirror of the default upper-body posture is itself
    q0 = kernel.standing_targets()
    np.testing.assert_allclose(np.asarray(kernel.mirror_joints(q0)), np.asarray(q0), atol=1e-6)


def test_params_from_action_maps_onto_the_ranges():
    ranges = kernel.policy_param_ranges()
    assert tuple(ranges) == kernel.MODULATED_FIELDS
    n = kernel.num_modulated()
    assert n == 12
    lo, hi, mid = (kernel.params_from_action(jnp.full((n,), a)) for a in (-1.0, 1.0, 0.0))
    for name, (r_lo, r_hi) in ranges.items():
        np.testing.assert_allclose(np.asarray(getattr(lo, name)), r_lo, atol=1e-6)
        np.testing.assert_allclose(np.asarray(getattr(hi, name)), r_hi, atol=1e-6)
        default = np.asarray(getattr(kernel.default_params(), name))
        np.testing.assert_allclose(np.asarray(getattr(mid, name)), default, atol=1e-6)  # a = 0: the kernel unchanged
        assert np.all(r_lo <= default + 1e-7) and np.all(default <= r_hi + 1e-7), name
    batch = kernel.params_from_action(jnp.zeros((7, 3, n)))
    assert batch.k_dcm.shape == (7, 3, 4) and batch.foot_separation.shape == (7, 3)


def _ideal_walk(params, n_steps, sensors0):
    """Kinematic walk: sensors of an ideal, infinitely stiff robot whose legs are at the commanded joint angles,
    support foot fixed where it stands (pelvis, feet and COM from the FK of the targets).

    The DCM tracker gains are zeroed: on a robot without dynamics the measured COM *is* the commanded one, so the
    tracker's feedback through the finite-difference COM velocity (gain 1 / (omega dt) = 45) would be an algebraic
    loop, not a test of the kinematics.
    """
    params = params._replace(k_dcm=jnp.zeros_like(params.k_dcm))

    def body(carry, _):
        state, sensors = carry
        q, state = kernel.step(params, state, sensors)
        # FK of the commanded legs, placed with the support foot fixed where it stands
        fk_r, _ = kernel.leg_fk(q[0:6], kernel.RIGHT)
        fk_l, _ = kernel.leg_fk(q[6:12], kernel.LEFT)
        right_sup = state.support == 0
        sup_world = jnp.where(right_sup, sensors.foot_pos[0], sensors.foot_pos[1])
        pelvis = sup_world - jnp.where(right_sup, fk_r, fk_l)
        feet = jnp.stack([pelvis + fk_r, pelvis + fk_l])
        com = jnp.concatenate([pelvis[:2] + jnp.asarray(coman.COM_OFFSET_XY), pelvis[2:] + coman.COM_ABOVE_PELVIS])
        com_vel = (com - sensors.com_pos) / kernel.CONTROL_DT
        new = sensors._replace(com_pos=com, com_vel=com_vel, foot_pos=feet, joint_pos=q)
        return (state, new), (q, state.ik_clamped, feet, state.support)

    state = kernel.init_state(sensors0, params=params)
    _, out = jax.lax.scan(body, (state, sensors0), None, length=n_steps)
    return out


@pytest.mark.slow
def test_policy_ranges_stay_kinematically_safe(make_sensors):
    """At the corners of the policy ranges (and random points of their boundary) the kinematic walk never needs a
    clamped IK target and the joint targets stay inside the limits."""
    ranges = kernel.policy_param_ranges()
    rng = np.random.default_rng(3)
    n = kernel.num_modulated()
    actions = np.sign(rng.uniform(-1, 1, (48, n)))  # random corners of the 12-d box
    actions[0] = 0.0
    params = kernel.params_from_action(jnp.asarray(actions, jnp.float32))
    n_steps = 240  # 1.2 s: 2-6 steps
    q, clamped, feet, support = jax.jit(jax.vmap(lambda p: _ideal_walk(p, n_steps, make_sensors())))(params)
    assert not np.any(np.asarray(clamped))
    lower = np.concatenate([coman.RIGHT_LEG_LOWER, coman.LEFT_LEG_LOWER])
    upper = np.concatenate([coman.RIGHT_LEG_UPPER, coman.LEFT_LEG_UPPER])
    q = np.asarray(q)[..., :12]
    assert np.all(q >= lower - 1e-6) and np.all(q <= upper + 1e-6)
    # feet never cross: left sole stays left of the right sole (heading 0)
    feet = np.asarray(feet)
    assert np.min(feet[..., 1, 1] - feet[..., 0, 1]) > 0.1
    # default parameters (row 0 is the mid-point, close to the defaults): support alternates every step
    sup = np.asarray(support)[0]
    assert np.count_nonzero(np.diff(sup)) >= 3
    assert set(ranges) <= set(kernel.Params._fields)


def test_default_params_walk_in_place_kinematically(make_sensors):
    q, clamped, feet, support = jax.jit(lambda: _ideal_walk(kernel.default_params(), 600, make_sensors()))()
    feet, support = np.asarray(feet), np.asarray(support)
    assert np.count_nonzero(np.diff(support)) == 9  # 3 s / 0.3 s, the first switch at t = 0.3 s
    # each foot rises by about the swing height and comes back to the ground; feet stay ~0.17 apart in place
    assert 0.02 < feet[:, 0, 2].max() < 0.04 and 0.02 < feet[:, 1, 2].max() < 0.04
    np.testing.assert_allclose(feet[-1, :, 2], 0.0, atol=2e-3)
    np.testing.assert_allclose(feet[-1, 1, 1] - feet[-1, 0, 1], 0.17, atol=0.01)
    assert np.max(np.abs(feet[:, :, 0])) < 0.02
    assert not np.any(np.asarray(clamped))


def test_init_state_arguments(make_sensors):
    s = kernel.init_state(make_sensors(), phase=0.5, first_swing_left=False)
    assert int(s.support) == 1 and abs(float(s.phase_time) - 0.15) < 1e-6 and bool(s.anchored)
    np.testing.assert_allclose(np.asarray(s.support_pos), [0.0, 0.085, 0.0], atol=1e-7)  # left foot supports
    s = kernel.init_state(phase=jnp.asarray(0.2), first_swing_left=jnp.asarray(True))
    assert int(s.support) == 0 and not bool(s.anchored)


@pytest.mark.parametrize("package", ["envs", "ppo", "experiments"])
def test_kernel_imports_nothing_from_the_rest(package):
    root = pathlib.Path(kernel.__file__).parent
    pattern = re.compile(rf"^\s*(from|import)\s+{package}(\.|\s|$)", re.M)
    for path in root.glob("*.py"):
        assert not pattern.search(path.read_text()), f"{path.name} imports {package}"
