"""Shared fixtures of the kernel tests: compiled kernel functions, nominal sensors."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import kernel


def nominal_sensors(com_xy=(0.0246, 0.0), com_vel=(0.0, 0.0), rpy=(0.0, 0.0, 0.0), gyro=(0.0, 0.0, 0.0)):
    """Sensors of the robot standing in the kernel's standing posture, feet at y = +-0.085 (world frame)."""
    return kernel.Sensors(
        torso_rpy=jnp.asarray(rpy, jnp.float32),
        torso_gyro=jnp.asarray(gyro, jnp.float32),
        com_pos=jnp.asarray([com_xy[0], com_xy[1], 0.49], jnp.float32),
        com_vel=jnp.asarray([com_vel[0], com_vel[1], 0.0], jnp.float32),
        foot_pos=jnp.asarray([[0.0, -0.085, 0.0], [0.0, 0.085, 0.0]], jnp.float32),
        foot_force=jnp.asarray([150.0, 150.0], jnp.float32),
        joint_pos=kernel.standing_targets(),
    )


@pytest.fixture(scope="session")
def jit_step():
    """One jitted ``kernel.step`` shared by all tests (compiled once per input shape)."""
    return jax.jit(kernel.step)


@pytest.fixture(scope="session")
def make_sensors():
    """The ``nominal_sensors`` factory (test modules cannot import conftest under --import-mode=importlib)."""
    return nominal_sensors


@pytest.fixture(scope="session")
def rng():
    return np.random.default_rng(12345)
