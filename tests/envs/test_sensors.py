"""quat_to_rpy against an independent implementation (scipy's intrinsic Z-Y-X Euler angles)."""

import numpy as np
from scipy.spatial.transform import Rotation

from envs.sensors import quat_to_rpy


def test_quat_to_rpy_matches_scipy_zyx_euler():
    rng = np.random.default_rng(0)
    rpy = np.stack([rng.uniform(-np.pi, np.pi, 500), rng.uniform(-1.5, 1.5, 500), rng.uniform(-np.pi, np.pi, 500)], 1)
    rot = Rotation.from_euler("ZYX", rpy[:, ::-1])  # R = Rz(yaw) Ry(pitch) Rx(roll)
    quat = rot.as_quat(scalar_first=True)  # (w, x, y, z), MuJoCo's order
    got = np.asarray(quat_to_rpy(quat.astype(np.float32)))
    np.testing.assert_allclose(got, rpy, atol=2e-4)
    # a +0.1 rad roll (left side up about +x) reads +0.1 in roll and nothing else
    np.testing.assert_allclose(np.asarray(quat_to_rpy(Rotation.from_euler("x", 0.1).as_quat(scalar_first=True))),
                               [0.1, 0.0, 0.0], atol=1e-6)
