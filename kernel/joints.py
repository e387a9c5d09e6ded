"""Canonical joint order of the 23 actuated COMAN joints.

This is the order of ``qpos[7:]``, ``qvel[6:]`` and ``ctrl`` in ``xml/coman.xml`` (the MJCF body tree is
written in this order), of the gait kernel's joint targets, and of the policy's residual actions.
Names are the IIT URDF's (the IIT COMAN URDF, ``xml/source/``).
"""

from __future__ import annotations

RIGHT_LEG = ("RHipSag", "RHipLat", "RHipYaw", "RKneeSag", "RAnkLat", "RAnkSag")
LEFT_LEG = ("LHipSag", "LHipLat", "LHipYaw", "LKneeSag", "LAnkLat", "LAnkSag")
WAIST = ("WaistLat", "WaistSag", "WaistYaw")
RIGHT_ARM = ("RShSag", "RShLat", "RShYaw", "RElbj")
LEFT_ARM = ("LShSag", "LShLat", "LShYaw", "LElbj")

JOINT_NAMES: tuple[str, ...] = RIGHT_LEG + LEFT_LEG + WAIST + RIGHT_ARM + LEFT_ARM
NUM_JOINTS = len(JOINT_NAMES)  # 23

RIGHT_LEG_IDX = tuple(range(0, 6))
LEFT_LEG_IDX = tuple(range(6, 12))
WAIST_IDX = tuple(range(12, 15))
RIGHT_ARM_IDX = tuple(range(15, 19))
LEFT_ARM_IDX = tuple(range(19, 23))
LEG_IDX = RIGHT_LEG_IDX + LEFT_LEG_IDX
ARM_IDX = RIGHT_ARM_IDX + LEFT_ARM_IDX

assert NUM_JOINTS == 23
