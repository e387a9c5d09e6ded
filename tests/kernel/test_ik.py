"""Closed-form leg IK and jnp FK (kernel/ik.py) against MuJoCo's forward kinematics of xml/coman.xml.

The exactness check runs the IK in float64 (``jax.enable_x64``); float32 is checked with looser tolerances.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
import pytest

from kernel import coman, joints
from kernel.ik import LEFT, REACH_MAX, RIGHT, leg_fk, leg_ik
from kernel.rotations import rot_x, rot_y, rot_z

XML = "xml/coman.xml"
N_POSES = 1200  # per leg


@pytest.fixture(scope="module")
def mj():
    import pathlib

    root = pathlib.Path(__file__).resolve().parents[2]
    model = mujoco.MjModel.from_xml_path(str(root / XML))
    return model, mujoco.MjData(model)


def _mujoco_sole_in_pelvis(mj, q_right, q_left):
    """Sole sites (r_sole, l_sole) relative to the Waist body, by mujoco.mj_kinematics: [(pos, rot)] x 2."""
    model, data = mj
    data.qpos[:] = 0.0
    data.qpos[3] = 1.0
    for names, q in ((joints.RIGHT_LEG, q_right), (joints.LEFT_LEG, q_left)):
        for name, angle in zip(names, q):
            data.qpos[model.joint(name).qposadr[0]] = angle
    mujoco.mj_kinematics(model, data)
    waist = model.body("Waist").id
    r_w, p_w = data.xmat[waist].reshape(3, 3), data.xpos[waist]
    out = []
    for site in ("r_sole", "l_sole"):
        sid = model.site(site).id
        out.append((r_w.T @ (data.site_xpos[sid] - p_w), r_w.T @ data.site_xmat[sid].reshape(3, 3)))
    return out


def _rot_angle(r_a, r_b):
    """Angle [rad] of the rotation r_a^T r_b (robust near 0)."""
    return 2.0 * np.arcsin(min(1.0, np.linalg.norm(r_a - r_b) / (2.0 * np.sqrt(2.0))))


def _random_reachable_poses(rng, side, n):
    """Random reachable sole poses: FK of random joints (knee flexed, inside the limits), plus random targets in a
    box around the walking posture kept when the IK reports them reachable."""
    lo, hi = np.array(side.lower), np.array(side.upper)
    lo = lo.copy()
    lo[3] = 0.05
    q = rng.uniform(lo + 0.02, hi - 0.02, (n, 6))
    with jax.enable_x64(True):
        pos, rot = leg_fk(jnp.asarray(q), side)
        pos, rot = np.asarray(pos), np.asarray(rot)
        # workspace box: the walking region +-10 cm, feet tilted up to 0.3 rad and turned up to 0.5 rad
        m = 4 * n
        y0 = side.hip_centre[1]
        box = np.stack([rng.uniform(-0.12, 0.12, m), y0 + rng.uniform(-0.1, 0.1, m), rng.uniform(-0.5, -0.33, m)], -1)
        a = rng.uniform(-1, 1, (m, 3)) * np.array([0.3, 0.3, 0.5])
        rbox = np.asarray(rot_z(jnp.asarray(a[:, 2])) @ rot_y(jnp.asarray(a[:, 1])) @ rot_x(jnp.asarray(a[:, 0])))
        _, flag = leg_ik(jnp.asarray(box), jnp.asarray(rbox), side)
        keep = ~np.asarray(flag)
    return np.concatenate([pos, box[keep][:n]]), np.concatenate([rot, rbox[keep][:n]])


@pytest.mark.slow
@pytest.mark.parametrize("side_name", ["right", "left"])
def test_ik_then_mujoco_fk_reproduces_the_target(mj, rng, side_name):
    side = RIGHT if side_name == "right" else LEFT
    pos, rot = _random_reachable_poses(rng, side, N_POSES)
    assert len(pos) >= 1000 + N_POSES // 2
    with jax.enable_x64(True):
        q, flag = jax.jit(leg_ik, static_argnums=2)(jnp.asarray(pos), jnp.asarray(rot), side)
        q = np.asarray(q)
    assert not np.any(np.asarray(flag))
    lo, hi = np.array(side.lower), np.array(side.upper)
    assert np.all(q >= lo) and np.all(q <= hi)
    rest = np.zeros(6)  # the other leg at zero
    max_p = max_r = 0.0
    for i in range(len(pos)):
        qr, ql = (q[i], rest) if side_name == "right" else (rest, q[i])
        p_mj, r_mj = _mujoco_sole_in_pelvis(mj, qr, ql)[0 if side_name == "right" else 1]
        max_p = max(max_p, float(np.max(np.abs(p_mj - pos[i]))))
        max_r = max(max_r, _rot_angle(r_mj, rot[i]))
    print(f"{side_name}: {len(pos)} poses, max position error {max_p:.2e} m, max rotation error {max_r:.2e} rad")
    assert max_p < 1e-9  # float64 IK against MuJoCo's float64 FK: measured 3e-16 m, 1e-15 rad
    assert max_r < 1e-9


def test_jnp_fk_matches_mujoco(mj, rng):
    for _ in range(50):
        qr = rng.uniform(RIGHT.lower, RIGHT.upper)
        ql = rng.uniform(LEFT.lower, LEFT.upper)
        mj_poses = _mujoco_sole_in_pelvis(mj, qr, ql)
        with jax.enable_x64(True):
            for q, side, (p_mj, r_mj) in ((qr, RIGHT, mj_poses[0]), (ql, LEFT, mj_poses[1])):
                p, r = leg_fk(jnp.asarray(q), side)
                np.testing.assert_allclose(np.asarray(p), p_mj, atol=1e-9)
                np.testing.assert_allclose(np.asarray(r), r_mj, atol=1e-9)


@pytest.mark.slow
def test_float32_round_trip(rng):
    pos, rot = _random_reachable_poses(rng, RIGHT, 500)
    q, flag = leg_ik(jnp.asarray(pos, jnp.float32), jnp.asarray(rot, jnp.float32), RIGHT)
    p2, r2 = leg_fk(q, RIGHT)
    assert q.dtype == jnp.float32
    assert np.max(np.abs(np.asarray(p2) - pos)) < 2e-5  # float32: ~1e-6 typical, worse near the stretched knee
    assert np.max(np.abs(np.asarray(r2) - rot)) < 1e-4


def test_unreachable_targets_are_clamped_and_flagged():
    eye = jnp.eye(3)
    too_far = jnp.asarray([0.0, -coman.HIP_Y, -(REACH_MAX + coman.ANKLE_TO_SOLE + 0.05)])
    q, flag = leg_ik(too_far, eye, RIGHT)
    assert bool(flag)
    np.testing.assert_allclose(float(q[3]), 0.0, atol=2e-3)  # stretched knee: the closest point of the workspace
    p, _ = leg_fk(q, RIGHT)
    np.testing.assert_allclose(np.asarray(p), [0.0, -coman.HIP_Y, -(REACH_MAX + coman.ANKLE_TO_SOLE)], atol=1e-4)
    # beyond a joint limit (hip adduction of the right leg past +0.4363): clamped and flagged
    crossing = jnp.asarray([0.0, 0.25, -0.35])
    q, flag = leg_ik(crossing, eye, RIGHT)
    assert bool(flag) and np.all(np.asarray(q) <= np.asarray(RIGHT.upper) + 1e-7)
    # a nominal walking pose is reachable and not flagged
    _, flag = leg_ik(jnp.asarray([0.0, -0.085, -0.455]), eye, RIGHT)
    assert not bool(flag)


def test_leg_joint_order_matches_kernel_joints():
    assert joints.RIGHT_LEG == ("RHipSag", "RHipLat", "RHipYaw", "RKneeSag", "RAnkLat", "RAnkSag")
    assert joints.LEFT_LEG == ("LHipSag", "LHipLat", "LHipYaw", "LKneeSag", "LAnkLat", "LAnkSag")
