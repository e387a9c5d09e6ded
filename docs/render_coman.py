"""Render the README picture of COMAN on the flat scene (``MUJOCO_GL=egl`` or ``osmesa`` without a display).

MUJOCO_GL=osmesa python docs/render_coman.py   # writes docs/coman.png
"""

import pathlib

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import mujoco

ROOT = pathlib.Path(__file__).resolve().parents[1]
m = mujoco.MjModel.from_xml_path(str(ROOT / "xml" / "scene_flat.xml"))
d = mujoco.MjData(m)
mujoco.mj_resetDataKeyframe(m, d, 0)
mujoco.mj_forward(m, d)
renderer = mujoco.Renderer(m, 480, 640)
cam = mujoco.MjvCamera()
cam.lookat[:] = [0.0, 0.0, 0.42]
cam.distance, cam.azimuth, cam.elevation = 1.6, 150.0, -12.0
renderer.update_scene(d, cam)
plt.imsave(ROOT / "docs" / "coman.png", renderer.render())
