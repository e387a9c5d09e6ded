"""COMAN geometry and joint-limit constants used by the gait kernel.

All numbers come from the IIT URDF (``xml/source/``, the IIT COMAN URDF). Frames follow the
URDF: x forward, y left, z up; the pelvis frame is the ``Waist`` link frame. Lengths in [m], angles in [rad].

Leg chain (identical axes on both sides, mirrored only by the hip-centre y offset and the joint limits)::

    Waist --HipSag (pitch, y)--> --HipLat (roll, x)--> --HipYaw (yaw, z)--> thigh
          --KneeSag (pitch, y) at HIP_TO_KNEE below the hip centre-->
          --AnkLat (roll, x)--> --AnkSag (pitch, y), both at KNEE_TO_ANKLE below the knee-->
          sole frame ANKLE_TO_SOLE below the ankle axes.

The three hip axes intersect at the hip centre (``HIP_CENTRE_*``): the HipYaw frame sits 0.1024 below it, but the yaw
axis is vertical through it. The two ankle axes intersect at the ankle centre.
"""

from __future__ import annotations

import numpy as np

from kernel import joints

GRAVITY = 9.81  # [m/s^2]

# --- leg kinematics (Waist frame, q = 0) -------------------------------------------------------------------------
HIP_Y = 0.0726  # lateral offset of each hip centre from the pelvis origin [m] (right: -HIP_Y, left: +HIP_Y)
HIP_CENTRE_RIGHT = np.array([0.0, -HIP_Y, 0.0])  # (3,) right hip centre in the pelvis frame [m]
HIP_CENTRE_LEFT = np.array([0.0, HIP_Y, 0.0])  # (3,) left hip centre in the pelvis frame [m]
HIP_TO_KNEE = 0.2258  # hip centre to KneeSag axis along the thigh [m] (HipYaw z 0.1024 + KneeSag z 0.1234)
KNEE_TO_ANKLE = 0.2010  # KneeSag axis to the AnkLat/AnkSag axes [m]
ANKLE_TO_SOLE = 0.0900  # ankle axes to the sole plane (sites ``r_sole`` / ``l_sole``) [m]
LEG_LENGTH = HIP_TO_KNEE + KNEE_TO_ANKLE + ANKLE_TO_SOLE  # hip centre to sole at q = 0 [m] (0.5168)

# Foot box: 0.20 x 0.10 m sole, x from -0.07 (heel) to +0.13 (toe), y +-0.05 about the ankle.
FOOT_LENGTH = 0.20  # [m]
FOOT_WIDTH = 0.10  # [m]
FOOT_CENTRE_X = 0.03  # foot-box centre ahead of the ankle axis [m]

# --- joint limits (URDF), leg order of kernel.joints: HipSag, HipLat, HipYaw, KneeSag, AnkLat, AnkSag -------------
RIGHT_LEG_LOWER = np.array([-1.9199, -1.0472, -0.8727, -0.1745, -0.6109, -1.2217])  # (6,) [rad]
RIGHT_LEG_UPPER = np.array([0.7854, 0.4363, 0.8727, 1.9199, 0.6109, 1.2217])  # (6,) [rad]
LEFT_LEG_LOWER = np.array([-1.9199, -0.4363, -0.8727, -0.1745, -0.6109, -1.2217])  # (6,) [rad]
LEFT_LEG_UPPER = np.array([0.7854, 1.0472, 0.8727, 1.9199, 0.6109, 1.2217])  # (6,) [rad]
# The IK never asks for a hyper-extended knee (the closed form gives q_knee >= 0 by construction).
KNEE_MIN_IK = 0.0  # [rad]

# --- nominal walking posture (the paper author's COMAN code, GitHub MohammadKasaei/HumanoidWalking) -------------
HIP_TO_ANKLE_HEIGHT = 0.365  # vertical hip-centre-to-ankle distance while walking [m]
# Whole-body COM relative to the pelvis origin in the standing posture (kernel.gait.standing_targets), measured with
# mujoco.mj_comPos on xml/coman.xml (31.46 kg; at q = 0 the URDF gives 0.5486 - 0.5168 = 0.032 m above the pelvis).
COM_ABOVE_PELVIS = 0.035  # [m]
COM_OFFSET_XY = np.array([0.0246, 0.0])  # (2,) horizontal, pelvis/heading frame [m]
# The LIP's ZMP (and so the planned COM over a support) sits this far ahead of the sole-frame origin (the ankle
# projection); the foot-box centre is FOOT_CENTRE_X = 0.03 ahead of it.
ZMP_OFFSET_X = 0.02  # [m]

# --- constant upper-body targets (order: WaistLat, WaistSag, WaistYaw, R arm 4, L arm 4) [rad] ----------------------
# Arms slightly abducted (shoulder roll: negative moves the right arm outwards) so that they clear the torso and
# thighs, elbows flexed (negative = flexion). The policy adds residuals on top.
WAIST_TARGETS = np.array([0.0, 0.0, 0.0])  # (3,) [rad]
RIGHT_ARM_TARGETS = np.array([0.0, -0.20, 0.0, -0.50])  # (4,) RShSag, RShLat, RShYaw, RElbj [rad]
LEFT_ARM_TARGETS = np.array([0.0, 0.20, 0.0, -0.50])  # (4,) LShSag, LShLat, LShYaw, LElbj [rad]

# --- sagittal mirror of the joint vector (for symmetry tests and the env's mirror) --------------------------------
# Mirroring in the x-z plane swaps right and left and negates every joint whose axis is not (anti)parallel to y
# (roll and yaw joints, and WaistLat whose axis (cos20, 0, sin20) lies in the x-z plane).
_NEGATED = ("HipLat", "HipYaw", "AnkLat", "WaistLat", "WaistYaw", "ShLat", "ShYaw")


def _mirror_tables() -> tuple[np.ndarray, np.ndarray]:
    """Permutation and sign of the sagittal mirror of a joint vector in kernel.joints order."""
    names = joints.JOINT_NAMES
    perm, sign = [], []
    for name in names:
        other, stem = name, name
        if name[0] in "RL" and (("L" if name[0] == "R" else "R") + name[1:]) in names:
            other = ("L" if name[0] == "R" else "R") + name[1:]
            stem = name[1:]
        perm.append(names.index(other))
        sign.append(-1.0 if stem in _NEGATED else 1.0)
    return np.array(perm), np.array(sign)


MIRROR_PERM, MIRROR_SIGN = _mirror_tables()  # (23,), (23,): q_mirrored = MIRROR_SIGN * q[MIRROR_PERM]
