"""Footstep planner, step-time planner and support switching (kernel/planners.py)."""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np

from kernel.planners import next_footstep, plan_footsteps, step_timing, support_switch


def test_walking_in_place_alternates_feet():
    steps = np.asarray(
        plan_footsteps(jnp.asarray([0.1, -0.085]), jnp.asarray(0), jnp.zeros(2), jnp.asarray(0.17), jnp.asarray(0.0), 6)
    )
    want_y = np.array([0.085, -0.085, 0.085, -0.085, 0.085, -0.085])
    np.testing.assert_allclose(steps[:, 1], want_y, atol=1e-6)
    np.testing.assert_allclose(steps[:, 0], 0.1, atol=1e-6)


def test_stride_parameters_in_the_heading_frame():
    # heading 90 deg: forward is world +y, "left" is world -x
    f = next_footstep(
        jnp.asarray([0.0, 0.0]), jnp.asarray(0), jnp.asarray([0.05, 0.01]), jnp.asarray(0.17), jnp.asarray(np.pi / 2)
    )
    np.testing.assert_allclose(np.asarray(f), [-(0.01 + 0.17), 0.05], atol=1e-6)
    # left support: the right foot goes to -y
    f = next_footstep(
        jnp.asarray([0.0, 0.085]), jnp.asarray(1), jnp.asarray([0.04, 0.0]), jnp.asarray(0.17), jnp.asarray(0.0)
    )
    np.testing.assert_allclose(np.asarray(f), [0.04, -0.085], atol=1e-6)


def test_step_timing():
    t_lift, t_land = step_timing(jnp.asarray(0.3), jnp.asarray(0.1))
    np.testing.assert_allclose([float(t_lift), float(t_land)], [0.03, 0.3], atol=1e-7)


def test_support_switch_takes_the_landed_foot():
    feet = jnp.asarray([[0.0, -0.085, 0.0], [0.02, 0.09, 0.001]])
    sw, sup, t, sup_pos, swing_pos = support_switch(jnp.asarray(0.2976), jnp.asarray(0.3), jnp.asarray(0), feet, 0.005)
    assert bool(sw) and int(sup) == 1 and float(t) == 0.0
    np.testing.assert_allclose(np.asarray(sup_pos), np.asarray(feet[1]))
    np.testing.assert_allclose(np.asarray(swing_pos), np.asarray(feet[0]))
    sw, sup, t, sup_pos, _ = support_switch(jnp.asarray(0.29), jnp.asarray(0.3), jnp.asarray(0), feet, 0.005)
    assert not bool(sw) and int(sup) == 0 and abs(float(t) - 0.29) < 1e-7
    np.testing.assert_allclose(np.asarray(sup_pos), np.asarray(feet[0]))
