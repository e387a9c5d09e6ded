"""mp4 videos of recorded ``qpos`` trajectories, rendered with ``mujoco.Renderer`` in a separate process.

Why a separate process: on a machine without a GPU, OpenGL is Mesa's software rasteriser (llvmpipe, through EGL or
OSMesa), which loads its own LLVM (``libLLVM-15.so``) and worker threads into the process; beside XLA:CPU's LLVM in a
process that goes on compiling JAX programs it makes later compilations crash (Debian 12, Mesa 22.3). The rendering
child gets the model and the trajectory in a
temporary folder, imports only mujoco, numpy and imageio-ffmpeg, and exits; the caller's process never touches GL.

The child picks the OpenGL backend before it imports mujoco (``MUJOCO_GL``: a value the user set is kept; unset,
``egl`` where libEGL exists -- the NVIDIA driver or Mesa --, else ``osmesa``).

    python experiments/common/video.py <folder>   # the child: model.mjb, qpos.npy and settings.json in <folder>
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

SETTINGS = ("fps", "width", "height", "distance", "azimuth", "elevation")


def gl_backend() -> str | None:
    """The ``MUJOCO_GL`` a rendering process should use here: the user's, else egl, else osmesa, else None."""
    import ctypes.util

    if os.environ.get("MUJOCO_GL"):
        return os.environ["MUJOCO_GL"]
    for backend, library in (("egl", "EGL"), ("osmesa", "OSMesa")):
        if ctypes.util.find_library(library):
            return backend
    return None


def _child_env() -> dict[str, str]:
    env = dict(os.environ)
    backend = gl_backend()
    if backend is not None:
        env["MUJOCO_GL"] = backend
    return env


def gl_works(timeout: float = 120.0) -> bool:
    """Whether a headless OpenGL context can be made here (in a child process, as the renderer makes it)."""
    code = "import mujoco; c = mujoco.GLContext(64, 48); c.make_current(); c.free()"
    try:
        return (
            subprocess.run(
                [sys.executable, "-c", code], env=_child_env(), capture_output=True, timeout=timeout
            ).returncode
            == 0
        )
    except subprocess.TimeoutExpired:
        return False


def write_video(mj_model, qpos: np.ndarray, dt: float, path: Path, args) -> int:
    """Renders ``qpos`` [T, nq] (one row per step of ``dt`` seconds) at ``args.fps`` into the mp4 ``path`` (camera
    following the pelvis at ``args.distance/azimuth/elevation``); returns the number of frames written."""
    import mujoco

    settings = {key: getattr(args, key) for key in SETTINGS}
    settings.update(dt=float(dt), path=str(Path(path).absolute()))
    with tempfile.TemporaryDirectory(prefix="render-") as folder:
        mujoco.mj_saveModel(mj_model, os.path.join(folder, "model.mjb"), None)  # mujoco C ext, no stubs  # pyright: ignore[reportAttributeAccessIssue]
        np.save(os.path.join(folder, "qpos.npy"), np.asarray(qpos, np.float64))
        Path(folder, "settings.json").write_text(json.dumps(settings))
        # run as a script, not ``-m experiments.common.video``: the package's __init__ imports JAX and MJX
        # no preexec_fn: the child is spawned without a fork of this (JAX-threaded) process, so no os.fork()
        # warning; it ties its own life to this process's (``_die_with_parent``, given this pid)
        proc = subprocess.run(
            [sys.executable, str(Path(__file__).resolve()), folder],
            env={**_child_env(), PARENT_PID: str(os.getpid())},
            capture_output=True,
            text=True,
        )
    if proc.returncode != 0:
        last = (proc.stderr.strip().splitlines() or [f"exit code {proc.returncode}"])[-1]
        raise RuntimeError(f"rendering {path} failed: {last}")
    return int(json.loads(proc.stdout.strip().splitlines()[-1])["frames"])


PARENT_PID = "HYBRID_RENDER_PARENT_PID"  # the command's pid, handed to the render child


def _die_with_parent() -> None:
    """In the child, first: SIGTERM it when the parent dies (Linux prctl PR_SET_PDEATHSIG), so a killed command
    leaves no renderer writing its mp4 on; a parent already gone by then ends it at once."""
    import ctypes
    import signal

    try:
        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, int(signal.SIGTERM))  # 1 = PR_SET_PDEATHSIG
    except OSError:  # not Linux: the child ends at the end of its frames
        return
    parent = os.environ.get(PARENT_PID)
    if parent and os.getppid() != int(parent):
        sys.exit(1)


def _render(folder: Path) -> int:
    """The child: renders the folder's trajectory into its mp4; returns the number of frames."""
    import imageio_ffmpeg
    import mujoco

    settings = json.loads((folder / "settings.json").read_text())
    model = mujoco.MjModel.from_binary_path(str(folder / "model.mjb"))  # mujoco C ext, no stubs  # pyright: ignore[reportAttributeAccessIssue]
    qpos = np.load(folder / "qpos.npy")
    data = mujoco.MjData(model)  # mujoco C ext, no stubs  # pyright: ignore[reportAttributeAccessIssue]
    every = max(1, int(round(1.0 / (settings["fps"] * settings["dt"]))))
    fps = 1.0 / (every * settings["dt"])
    width, height = settings["width"], settings["height"]
    renderer = mujoco.Renderer(model, height, width)
    camera = mujoco.MjvCamera()  # mujoco C ext, no stubs  # pyright: ignore[reportAttributeAccessIssue]
    camera.distance, camera.azimuth, camera.elevation = (
        settings["distance"],
        settings["azimuth"],
        settings["elevation"],
    )
    path = Path(settings["path"])
    path.parent.mkdir(parents=True, exist_ok=True)
    writer = imageio_ffmpeg.write_frames(
        str(path), (width, height), fps=fps, codec="libx264", pix_fmt_out="yuv420p", quality=7, macro_block_size=1
    )
    writer.send(None)
    frames = 0
    try:
        for q in qpos[::every]:
            data.qpos[:] = q
            mujoco.mj_forward(model, data)  # mujoco C ext, no stubs  # pyright: ignore[reportAttributeAccessIssue]
            camera.lookat[:] = [data.qpos[0], data.qpos[1], 0.45]
            renderer.update_scene(data, camera)
            writer.send(np.ascontiguousarray(renderer.render()))
            frames += 1
    finally:
        writer.close()
        renderer.close()
    return frames


if __name__ == "__main__":
    _die_with_parent()
    print(json.dumps({"frames": _render(Path(sys.argv[1]))}))
