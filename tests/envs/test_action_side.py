"""The action side of the env: residual saturation per joint, the map of the 12 parameter actions at -1, 0, +1 onto
every ``kernel.Params`` field (with and without a step-length command), reset noise bounds."""

from __future__ import annotations

import jax
import numpy as np
import pytest

import kernel
from envs.registry import make_env
from kernel import joints

pytestmark = pytest.mark.slow  # every test here compiles the robot env or the kernel loop


def _kind(name: str) -> str:
    if name.startswith("Waist"):
        return "waist"
    return {
        "HipSag": "hip",
        "HipLat": "hip",
        "HipYaw": "hip",
        "KneeSag": "knee",
        "AnkLat": "ankle",
        "AnkSag": "ankle",
        "ShSag": "shoulder",
        "ShLat": "shoulder",
        "ShYaw": "shoulder",
        "Elbj": "elbow",
    }[name[1:]]


def test_residual_saturation_per_joint_follows_the_config():
    env = make_env("l1", **{"residual_limits.knee": 0.25})
    limits = env.config.residual_limits
    expected = [limits[_kind(n)] for n in joints.JOINT_NAMES]
    np.testing.assert_allclose(np.asarray(env.residual_scale), expected)
    assert np.asarray(env.residual_scale)[joints.JOINT_NAMES.index("RKneeSag")] == 0.25


def test_parameter_actions_map_minus_one_zero_plus_one_to_low_default_high():
    ranges = kernel.policy_param_ranges()
    for scenario, command in (("l1", (0.0, 0.0)), ("walk", (0.05, 0.0))):
        env = make_env(scenario)
        default = kernel.default_params()
        for a, pick in ((-1.0, 0), (0.0, None), (1.0, 1)):
            params = env.kernel_params(np.full(12, a, np.float32))
            for field in kernel.MODULATED_FIELDS:
                want = np.asarray(getattr(default, field) if pick is None else ranges[field][pick], np.float32)
                if field == "step_length":
                    want = want + np.asarray(command, np.float32)  # the command shifts the step-length range
                np.testing.assert_allclose(
                    np.asarray(getattr(params, field)),
                    want,
                    rtol=1e-6,
                    atol=1e-7,
                    err_msg=f"{scenario} {field} at a={a}",
                )
            for field in set(kernel.Params._fields) - set(kernel.MODULATED_FIELDS):  # untouched by the actions
                np.testing.assert_array_equal(
                    np.asarray(getattr(params, field)), np.asarray(getattr(env.base_params, field))
                )
        # half-way between default and high at a = +0.5 (piecewise linear)
        half = env.kernel_params(np.full(12, 0.5, np.float32))
        np.testing.assert_allclose(
            np.asarray(half.step_time), 0.5 * (float(default.step_time) + float(ranges["step_time"][1])), rtol=1e-6
        )
    assert sum(int(np.size(getattr(kernel.default_params(), f))) for f in kernel.MODULATED_FIELDS) == 12


def test_reset_noise_stays_in_its_bounds(l1):
    env = l1.env
    state = l1.reset(jax.random.split(jax.random.PRNGKey(11), 8))
    dq = np.asarray(state.pipeline_state.qpos)[:, 7:30] - env.home_qpos[7:30]
    v = np.asarray(state.pipeline_state.qvel)[:, :6]
    noise_q, noise_v = env.config.init_joint_noise, env.config.init_vel_noise
    assert np.all(np.abs(dq) <= noise_q + 1e-6) and np.abs(dq).max() > 0.5 * noise_q
    assert np.all(np.abs(v) <= noise_v + 1e-6) and np.abs(v).max() > 0.5 * noise_v
    assert np.all(np.asarray(state.pipeline_state.qvel)[:, 6:] == 0.0)
