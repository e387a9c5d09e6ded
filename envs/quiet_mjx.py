"""Import ``mujoco.mjx`` without its "Failed to import warp" / "Failed to import mujoco_warp" lines.

MJX prints them (on stdout) whenever its optional Warp backend is not installed; this project uses MJX's JAX backend,
so they are not errors, but they read as one. Any other line MJX prints while importing is passed through.

MuJoCo picks its OpenGL backend from ``MUJOCO_GL`` once, when it is imported; unset, it would try GLFW, which needs a
display. ``import_mjx`` therefore defaults it, before the first import, to a headless backend this machine has: EGL
(NVIDIA driver or Mesa), else OSMesa (``experiments.render``). A value the user set is kept.
"""

from __future__ import annotations

import contextlib
import io
import sys


def default_gl() -> None:
    """Sets ``MUJOCO_GL`` to ``egl`` or ``osmesa`` where unset, mujoco not yet imported and the library exists."""
    import ctypes.util
    import os

    if "MUJOCO_GL" in os.environ or "mujoco" in sys.modules:
        return
    for backend, library in (("egl", "EGL"), ("osmesa", "OSMesa")):
        if ctypes.util.find_library(library):
            os.environ["MUJOCO_GL"] = backend
            return


def import_mjx() -> None:
    """Imports ``mujoco.mjx`` once, filtering the two Warp lines (a no-op once it is imported)."""
    if "mujoco.mjx" in sys.modules:
        return
    default_gl()
    buffer = io.StringIO()
    with contextlib.redirect_stdout(buffer):
        import mujoco.mjx  # noqa: F401
    for line in buffer.getvalue().splitlines():
        if not (line.startswith("Failed to import warp") or line.startswith("Failed to import mujoco_warp")):
            print(line)
