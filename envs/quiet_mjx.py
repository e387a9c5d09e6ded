"""Import ``mujoco.mjx`` without its "Failed to import warp" / "Failed to import mujoco_warp" lines.

MJX prints them (on stdout) whenever its optional Warp backend is not installed; this project uses MJX's JAX backend,
so they are not errors, but they read as one. Any other line MJX prints while importing is passed through.

OpenGL is left alone here: videos are rendered in a child process that picks its backend (``experiments.common.video``).
"""

from __future__ import annotations

import contextlib
import io
import sys


def import_mjx() -> None:
    """Imports ``mujoco.mjx`` once, filtering the two Warp lines (a no-op once it is imported)."""
    if "mujoco.mjx" in sys.modules:
        return
    buffer = io.StringIO()
    with contextlib.redirect_stdout(buffer):
        import mujoco.mjx  # noqa: F401
    for line in buffer.getvalue().splitlines():
        if not (line.startswith("Failed to import warp") or line.startswith("Failed to import mujoco_warp")):
            print(line)
