"""Paths and names of the COMAN model and its scenes (``xml/``); indices are derived from these at init."""

from __future__ import annotations

import pathlib

XML_DIR = pathlib.Path(__file__).resolve().parents[1] / "xml"
ROBOT_XML = XML_DIR / "coman.xml"
SCENE_XML = {
    "flat": XML_DIR / "scene_flat.xml",
    "uneven": XML_DIR / "scene_uneven.xml",
    "tilt": XML_DIR / "scene_tilt.xml",
    "rotate": XML_DIR / "scene_rotate.xml",
}

ROOT_BODY = "Waist"  # floating base: pelvis, carries the IMU
TORSO_BODY = "DWYTorso"  # upper torso: pushes are applied at its centre of mass
IMU_SITE = "imu"
SOLE_SITES = ("r_sole", "l_sole")  # [right, left], as everywhere in this project
FOOT_GEOMS = ("r_foot", "l_foot")  # sole boxes (flat ground, platforms, foot-foot contact)
SOLE_SPHERES = (tuple(f"r_sole{i}" for i in range(6)), tuple(f"l_sole{i}" for i in range(6)))  # on the heightfield
GROUND_GEOMS = ("floor", "platform")  # those present in a scene are the ground
HOME_KEY = "home"

# Where the 23 actuated joints (kernel.joints order) sit in the robot's qpos, qvel and ctrl (xml/coman.xml writes its
# body tree in that order, after the floating base: 7 qpos and 6 qvel entries); a scene's own actuators come after.
from kernel.joints import NUM_JOINTS  # noqa: E402

JOINT_QPOS = slice(7, 7 + NUM_JOINTS)  # qpos[7:30]
JOINT_QVEL = slice(6, 6 + NUM_JOINTS)  # qvel[6:29]
JOINT_CTRL = slice(0, NUM_JOINTS)  # ctrl[:23]; ctrl[23:] are the scene's actuators
from kernel.gait import CONTROL_DT  # noqa: E402,F401 -- [s] the kernel's control period (200 Hz, the paper's)
