"""kernel/coman.py constants against xml/coman.xml: joint limits, sole offset, and the calibrated COM offsets."""

from __future__ import annotations

import pathlib

import mujoco
import numpy as np
import pytest

import kernel
from kernel import coman, joints

ROOT = pathlib.Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def model():
    return mujoco.MjModel.from_xml_path(str(ROOT / "xml" / "coman.xml"))


def test_leg_joint_limits_match_the_model(model):
    for names, lo, hi in (
        (joints.RIGHT_LEG, coman.RIGHT_LEG_LOWER, coman.RIGHT_LEG_UPPER),
        (joints.LEFT_LEG, coman.LEFT_LEG_LOWER, coman.LEFT_LEG_UPPER),
    ):
        rng = np.array([model.jnt_range[model.joint(n).id] for n in names])
        np.testing.assert_allclose(rng[:, 0], lo, atol=1e-4)
        np.testing.assert_allclose(rng[:, 1], hi, atol=1e-4)


def test_model_qpos_order_is_kernel_joints(model):
    adr = [model.joint(n).qposadr[0] for n in joints.JOINT_NAMES]
    assert adr == list(range(7, 7 + joints.NUM_JOINTS))


def test_standing_posture_and_com_offsets(model):
    """In kernel.standing_targets the soles are flat, 0.17 m apart, 0.455 m below the pelvis, and the whole-body COM
    sits where kernel/coman.py says (COM_OFFSET_XY, COM_ABOVE_PELVIS), within 3 mm."""
    data = mujoco.MjData(model)
    data.qpos[3] = 1.0
    data.qpos[7:] = np.asarray(kernel.standing_targets())
    mujoco.mj_kinematics(model, data)
    mujoco.mj_comPos(model, data)
    waist = model.body("Waist").id
    soles = np.array([data.site_xpos[model.site(s).id] for s in ("r_sole", "l_sole")]) - data.xpos[waist]
    np.testing.assert_allclose(soles[:, 2], -(kernel.default_params().com_height - coman.COM_ABOVE_PELVIS), atol=1e-6)
    np.testing.assert_allclose(soles[1, 1] - soles[0, 1], 0.17, atol=1e-6)
    for s in ("r_sole", "l_sole"):
        np.testing.assert_allclose(data.site_xmat[model.site(s).id].reshape(3, 3), np.eye(3), atol=1e-6)
    com = data.subtree_com[waist] - data.xpos[waist]
    np.testing.assert_allclose(com[:2], coman.COM_OFFSET_XY, atol=3e-3)
    np.testing.assert_allclose(com[2], coman.COM_ABOVE_PELVIS, atol=3e-3)
    # the COM is planned ZMP_OFFSET_X ahead of the sole origin: in the standing posture it is there
    np.testing.assert_allclose(com[0] - soles[:, 0].mean(), coman.ZMP_OFFSET_X, atol=3e-3)
