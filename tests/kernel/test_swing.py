"""Swing-foot cubic spline (kernel/swing.py): endpoints, zero end velocities, apex, velocity consistency."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from kernel.swing import swing_foot_trajectory

P0 = jnp.asarray([0.01, 0.085, 0.0])
P1 = jnp.asarray([0.06, 0.12, 0.01])
H, T_LIFT, T_LAND = 0.03, 0.03, 0.30


def _traj(t):
    return swing_foot_trajectory(P0, P1, jnp.asarray(H), jnp.asarray(t), jnp.asarray(T_LIFT), jnp.asarray(T_LAND))


def test_endpoints_and_zero_end_velocities():
    for t, want in ((0.0, P0), (T_LIFT, P0), (T_LAND, P1), (0.4, P1)):
        pos, vel = _traj(t)
        np.testing.assert_allclose(np.asarray(pos), np.asarray(want), atol=1e-7)
        np.testing.assert_allclose(np.asarray(vel), 0.0, atol=1e-7)
    # just inside the swing the velocity is still ~0 (the spline starts and ends with zero slope)
    for t in (T_LIFT + 1e-4, T_LAND - 1e-4):
        _, vel = _traj(t)
        assert np.max(np.abs(np.asarray(vel))) < 0.01


def test_apex_and_monotone_horizontal_motion():
    mid = 0.5 * (T_LIFT + T_LAND)
    pos, vel = _traj(mid)
    np.testing.assert_allclose(float(pos[2]), 0.5 * (P0[2] + P1[2]) + H, atol=1e-7)
    np.testing.assert_allclose(float(vel[2]), float((P1[2] - P0[2]) * 1.5 / (T_LAND - T_LIFT)), atol=1e-5)
    ts = np.linspace(T_LIFT, T_LAND, 200)
    xs = np.asarray(jax.vmap(lambda t: _traj(t)[0])(jnp.asarray(ts)))
    assert np.all(np.diff(xs[:, 0]) >= -1e-7) and np.all(np.diff(xs[:, 1]) >= -1e-7)
    assert xs[:, 2].max() <= float(P1[2]) + H + 1e-6 and xs[:, 2].min() >= -1e-7


def test_velocity_is_the_time_derivative():
    with jax.enable_x64(True):
        p0, p1 = jnp.asarray(np.asarray(P0), jnp.float64), jnp.asarray(np.asarray(P1), jnp.float64)
        f = lambda t: swing_foot_trajectory(p0, p1, H, t, T_LIFT, T_LAND)
        for t in (0.05, 0.12, 0.2, 0.29):
            h = 1e-6
            fd = (np.asarray(f(t + h)[0]) - np.asarray(f(t - h)[0])) / (2 * h)
            np.testing.assert_allclose(np.asarray(f(t)[1]), fd, atol=1e-6)
