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
from kernel.gait import CONTROL_DT  # noqa: E402,F401 -- [s] 200 Hz, the paper's control period; the kernel's
