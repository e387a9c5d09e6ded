"""DCM next-step adjustment (paper eq. 1) and its kinematic bounds (kernel/dcm.py)."""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np

from kernel.dcm import StepLimits, adjust_footstep, clamp_footstep, dcm_deadband, measured_dcm, next_step_eq1
from kernel.rotations import rotate_z_2d


def test_eq1_equals_formula(rng):
    f_i = rng.uniform(-0.2, 0.2, (100, 2))
    zeta = rng.uniform(-0.3, 0.3, (100, 2))
    omega = rng.uniform(4.0, 5.0, 100)
    big_t = rng.uniform(0.2, 0.5, 100)
    t = rng.uniform(0.0, 1.0, 100) * big_t
    got = np.asarray(next_step_eq1(*(jnp.asarray(a, jnp.float32) for a in (f_i, zeta, omega, big_t, t))))
    want = f_i + (zeta - f_i) * np.exp(omega * (big_t - t))[:, None]
    np.testing.assert_allclose(got, want, rtol=1e-5, atol=1e-6)
    # at the end of the step the foothold is the DCM itself (capture point)
    at_end = next_step_eq1(
        jnp.asarray(f_i), jnp.asarray(zeta), jnp.asarray(omega), jnp.asarray(big_t), jnp.asarray(big_t)
    )
    np.testing.assert_allclose(np.asarray(at_end), zeta, atol=1e-6)


def test_measured_dcm_uses_com_position_and_velocity():
    com = jnp.asarray([0.1, -0.02, 0.49])
    vel = jnp.asarray([0.3, 0.1, -0.5])  # the vertical component is ignored
    np.testing.assert_allclose(
        np.asarray(measured_dcm(com, vel, jnp.asarray(4.0))), [0.1 + 0.075, -0.02 + 0.025], atol=1e-7
    )


def test_clamp_respects_bounds_and_never_crosses(rng):
    lim = StepLimits(max_length=0.2, min_width=0.12, max_width=0.36)
    n = 2000
    support_pos = rng.uniform(-1, 1, (n, 2))
    support = rng.integers(0, 2, n)
    heading = rng.uniform(-np.pi, np.pi, n)
    candidate = support_pos + rng.uniform(-0.8, 0.8, (n, 2))
    out = np.asarray(
        clamp_footstep(
            jnp.asarray(candidate), jnp.asarray(support_pos), jnp.asarray(support), jnp.asarray(heading), lim
        )
    )
    rel = np.asarray(rotate_z_2d(jnp.asarray(out - support_pos), -jnp.asarray(heading)))
    sigma = np.where(support == 0, 1.0, -1.0)  # right support: the left foot lands at +y
    tol = 1e-5
    assert np.all(np.abs(rel[:, 0]) <= lim.max_length + tol)
    assert np.all(sigma * rel[:, 1] >= lim.min_width - tol)  # no leg crossing
    assert np.all(sigma * rel[:, 1] <= lim.max_width + tol)
    # a feasible candidate is left unchanged
    rel_ok = np.stack([rng.uniform(-0.19, 0.19, n), sigma * rng.uniform(0.13, 0.35, n)], -1)
    ok = support_pos + np.asarray(rotate_z_2d(jnp.asarray(rel_ok), jnp.asarray(heading)))
    out_ok = clamp_footstep(jnp.asarray(ok), jnp.asarray(support_pos), jnp.asarray(support), jnp.asarray(heading), lim)
    np.testing.assert_allclose(np.asarray(out_ok), ok, atol=2e-6)


def test_adjustment_is_eq1_on_the_deviation_beyond_the_dead_band():
    nominal = jnp.asarray([0.0, 0.17])
    f_i = jnp.asarray([0.0, 0.0])
    zeta_d = jnp.asarray([0.02, -0.03])
    omega, big_t, t = jnp.asarray(4.47), jnp.asarray(0.3), jnp.asarray(0.1)
    gain = float(np.exp(4.47 * 0.2))
    # inside the dead band: no change
    same = adjust_footstep(nominal, f_i, zeta_d + jnp.asarray([0.01, -0.015]), zeta_d, omega, big_t, t, 0.02)
    np.testing.assert_allclose(np.asarray(same), np.asarray(nominal), atol=1e-7)
    # beyond it: eq. 1 applied to the excess of the deviation
    zeta = zeta_d + jnp.asarray([0.05, -0.03])
    got = adjust_footstep(nominal, f_i, zeta, zeta_d, omega, big_t, t, 0.02)
    want = np.asarray(nominal) + np.array([0.03, -0.01]) * gain
    np.testing.assert_allclose(np.asarray(got), want, rtol=1e-5, atol=1e-6)
    # dead band 0: exactly the difference of two eq. 1 evaluations
    got0 = adjust_footstep(nominal, f_i, zeta, zeta_d, omega, big_t, t, 0.0)
    want0 = nominal + next_step_eq1(f_i, zeta, omega, big_t, t) - next_step_eq1(f_i, zeta_d, omega, big_t, t)
    np.testing.assert_allclose(np.asarray(got0), np.asarray(want0), atol=1e-6)
    np.testing.assert_allclose(np.asarray(dcm_deadband(jnp.asarray([0.05, -0.01]), 0.02)), [0.03, 0.0], atol=1e-7)
