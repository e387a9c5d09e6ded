"""LIP boundary-value COM planner (kernel/lip.py) against its ODE and boundary conditions."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from kernel.lip import dcm_of, dcm_rate_of, lip_bvp, lip_omega


def _cases(rng, n=64):
    c0 = rng.uniform(-0.1, 0.1, (n, 2))
    cf = rng.uniform(-0.1, 0.1, (n, 2))
    p = rng.uniform(-0.15, 0.15, (n, 2))
    omega = np.sqrt(9.81 / rng.uniform(0.4, 0.55, n))
    big_t = rng.uniform(0.2, 0.5, n)
    return c0, cf, p, omega, big_t


def test_omega_is_sqrt_g_over_cz():
    np.testing.assert_allclose(float(lip_omega(jnp.asarray(0.49))), np.sqrt(9.81 / 0.49), rtol=1e-6)


def test_bvp_meets_boundaries_and_ode_float64(rng):
    c0, cf, p, omega, big_t = _cases(rng)
    with jax.enable_x64(True):
        c_start, _, _ = lip_bvp(c0, cf, p, omega, np.zeros_like(big_t), big_t)
        c_end, _, _ = lip_bvp(c0, cf, p, omega, big_t, big_t)
        np.testing.assert_allclose(np.asarray(c_start), c0, atol=1e-12)
        np.testing.assert_allclose(np.asarray(c_end), cf, atol=1e-12)
        # ODE c'' = omega^2 (c - p): central second difference of c(t) against the closed-form c''
        h = 1e-4
        for frac in (0.1, 0.37, 0.5, 0.83):
            t = frac * big_t
            cm, _, _ = lip_bvp(c0, cf, p, omega, t - h, big_t)
            c, cd, cdd = lip_bvp(c0, cf, p, omega, t, big_t)
            cp, _, _ = lip_bvp(c0, cf, p, omega, t + h, big_t)
            fd_acc = (np.asarray(cp) - 2 * np.asarray(c) + np.asarray(cm)) / h**2
            ode_acc = omega[:, None] ** 2 * (np.asarray(c) - p)
            np.testing.assert_allclose(np.asarray(cdd), ode_acc, atol=1e-9)
            # the finite difference carries ~1e-8 m/s^2 rounding at h = 1e-4; the closed form is exact
            np.testing.assert_allclose(fd_acc, ode_acc, atol=1e-6)
            fd_vel = (np.asarray(cp) - np.asarray(cm)) / (2 * h)
            np.testing.assert_allclose(np.asarray(cd), fd_vel, atol=1e-7)
            assert c.dtype == jnp.float64


def _numpy_bvp(c0, cf, p, omega, t, big_t):
    w, tt, bt = omega[:, None], t[:, None], big_t[:, None]
    return p + ((cf - p) * np.sinh(w * tt) + (c0 - p) * np.sinh(w * (bt - tt))) / np.sinh(w * bt)


def test_float32_agrees_with_float64_reference(rng):
    c0, cf, p, omega, big_t = _cases(rng)
    t = rng.uniform(0.0, 1.0, big_t.shape) * big_t
    ref = _numpy_bvp(c0, cf, p, omega, t, big_t)
    f32 = lambda a: jnp.asarray(a, jnp.float32)
    c, _, _ = lip_bvp(f32(c0), f32(cf), f32(p), f32(omega), f32(t), f32(big_t))
    assert c.dtype == jnp.float32
    scale = np.maximum(np.abs(ref), np.abs(p) + 0.1)  # relative to the size of the coordinates
    assert np.max(np.abs(np.asarray(c) - ref) / scale) < 1e-5


def test_dcm_and_its_rate_follow_the_lip(rng):
    c0, cf, p, omega, big_t = _cases(rng)
    with jax.enable_x64(True):
        t = 0.3 * big_t
        c, cd, cdd = lip_bvp(c0, cf, p, omega, t, big_t)
        zeta = dcm_of(c, cd, omega)
        np.testing.assert_allclose(np.asarray(zeta), np.asarray(c) + np.asarray(cd) / omega[:, None], atol=1e-14)
        # LIP: zeta' = omega (zeta - p) (second row of paper eq. 3)
        np.testing.assert_allclose(
            np.asarray(dcm_rate_of(cd, cdd, omega)), omega[:, None] * (np.asarray(zeta) - p), atol=1e-12
        )
