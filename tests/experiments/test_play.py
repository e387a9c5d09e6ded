"""``experiments.play``: headless it plays ``experiments.evaluate``'s episode; under a real X server (Xvfb, Mesa) the
window opens, a push key and the mouse perturbation reach the robot, and the window is not blank; a missing display,
OpenGL library or bad path is one line and exit code 2."""

from __future__ import annotations

import json
import os
import shutil
import struct
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from experiments import evaluate, play

REPO = Path(__file__).resolve().parents[2]
X_TOOLS = ("Xvfb", "xdotool", "xwd")  # Debian: xvfb, xdotool, x11-apps (.ci/run installs them)


def _json(text: str) -> dict:
    return json.loads([ln for ln in text.splitlines() if ln.startswith("{")][-1])


@pytest.mark.slow
def test_headless_plays_the_episode_of_evaluate(l1_policy, capsys):
    """Same policy, seed and push schedule: the same episode (length, return, NNI), and a key push changes it. (An
    untrained L1 policy folder: what is compared is the two commands' episodes, not the policy's skill.)"""
    args = [f"path={l1_policy}", "seed=3"]
    assert play.main([*args, "headless=true", "seconds=3", "compilation_cache="]) == 0
    played = _json(capsys.readouterr().out)
    assert evaluate.main([*args, "episodes=1", "eval_envs=1", "max_seconds=3", "progress=false"]) == 0
    evaluated = _json(capsys.readouterr().out)
    assert played["episode_length"] == evaluated["mean_episode_length"] > 0
    assert played["episode_return"] == pytest.approx(evaluated["mean_return"], rel=1e-5)
    assert played["nni_mean"] == pytest.approx(evaluated["nni"], rel=1e-4) and played["nni_mean"] > 0
    assert played["window"] is False and played["key_pushes"] == 0 and played["realtime_factor"] > 0

    # a paper push from behind at 0.5 s, the schedule's own off: one push, counted, and another trajectory
    assert play.main([*args, "headless=true", "seconds=3", "events=0.5:schedule,0.5:up", "compilation_cache="]) == 0
    pushed = _json(capsys.readouterr().out)
    assert pushed["key_pushes"] == 1 and pushed["pushes"] == 1
    assert pushed["torso_xyz"] != played["torso_xyz"]


@pytest.mark.parametrize(
    "argv, env, needle",
    [
        (["path=runs/none"], {}, "path='runs/none'"),
        (["path=baseline", "events=2:jump"], {}, "events entry '2:jump' is not t:key"),
        ([], {"DISPLAY": ""}, "no display: DISPLAY is not set"),
        ([], {"DISPLAY": ":4711"}, "no display: GLFW cannot open DISPLAY=':4711'"),
        ([], {"DISPLAY": ":4711", "PYGLFW_LIBRARY": "/nonexistent/libglfw.so"}, "no OpenGL window possible"),
    ],
    ids=["bad-path", "bad-event", "no-display", "no-x-server", "no-gl-library"],
)
@pytest.mark.slow
def test_bad_input_is_one_line_and_exit_2(argv, env, needle):
    proc = subprocess.run(
        [sys.executable, "-m", "experiments.play", *(argv or ["path=baseline"])],
        cwd=REPO,
        env={**os.environ, **env},
        capture_output=True,
        text=True,
        timeout=300,
    )
    err = [ln for ln in proc.stderr.splitlines() if ln.strip()]
    assert proc.returncode == 2 and len(err) == 1 and needle in err[0], proc.stderr[-2000:]
    assert proc.stdout == ""


def _xwd_pixels(data: bytes) -> np.ndarray:
    """An ``xwd`` dump (ZPixmap, 3 or 4 bytes a pixel, blue first) -> [H, W, 3] uint8 RGB."""
    fields = struct.unpack(">25I", data[:100])
    header, width, height, line, colors = fields[0], fields[4], fields[5], fields[12], fields[19]
    start = header + 12 * colors
    per_pixel = line // width  # (Xvfb at depth 24 pads each pixel to 4 bytes, whatever bits_per_pixel says)
    assert per_pixel in (3, 4), (line, width)
    rows = np.frombuffer(data[start : start + line * height], np.uint8).reshape(height, line)
    return rows[:, : per_pixel * width].reshape(height, width, per_pixel)[..., 2::-1]


def _drawn(pixels: np.ndarray) -> bool:
    """The viewer's window (the top-left 640 x 480) shows a rendered scene: varied shading (the UI alone is a few
    flat colours on black)."""
    window_px = pixels[:480, :640].reshape(-1, 3)
    return bool(window_px.std() > 10 and len(np.unique(window_px[::97], axis=0)) > 50)


@pytest.fixture
def xserver():
    """A fresh Xvfb display (24-bit, Mesa's GLX), its DISPLAY string."""
    if missing := [t for t in X_TOOLS if shutil.which(t) is None]:
        pytest.skip(f"{', '.join(missing)} not installed (Debian: xvfb xdotool x11-apps; .ci/run installs them)")
    n = next(i for i in range(90, 200) if not Path(f"/tmp/.X11-unix/X{i}").exists())
    proc = subprocess.Popen(
        ["Xvfb", f":{n}", "-screen", "0", "1280x720x24", "-nolisten", "tcp"],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    for _ in range(100):
        if Path(f"/tmp/.X11-unix/X{n}").exists():
            break
        time.sleep(0.1)
    yield f":{n}"
    proc.terminate()
    proc.wait(timeout=10)


@pytest.mark.slow
def test_window_under_xvfb_takes_a_push_key_and_the_mouse(xserver, tmp_path):
    env = {**os.environ, "DISPLAY": xserver, "PYTHONUNBUFFERED": "1"}
    log = tmp_path / "play.err"
    with open(log, "w") as err:
        proc = subprocess.Popen(
            # the schedule's pushes off: the key's push is the only one
            [sys.executable, "-m", "experiments.play", "path=baseline", "seconds=30", "env.push.interval=(50,50)"],
            cwd=REPO,
            env=env,
            stdout=subprocess.PIPE,
            stderr=err,
            text=True,
        )
    try:
        deadline = time.monotonic() + 240
        while "viewer open" not in log.read_text():
            assert proc.poll() is None and time.monotonic() < deadline, log.read_text()[-2000:]
            time.sleep(0.5)
        x = lambda *a: subprocess.run(["xdotool", *a], env=env, check=True, capture_output=True, text=True)
        window = x("search", "--sync", "--name", "MuJoCo").stdout.split()[0]
        x("windowfocus", "--sync", window)
        # the window's first frames can be the bare UI (under a loaded CPU, seconds before the scene is drawn): the
        # screen again until the scene shows or 60 s pass
        shot_deadline = time.monotonic() + 60
        while True:
            time.sleep(1.0)
            shot = subprocess.run(["xwd", "-root", "-silent"], env=env, check=True, capture_output=True).stdout
            if _drawn(_xwd_pixels(shot)) or time.monotonic() > shot_deadline:
                break
        # the viewer's perturbation: double-click the robot (the tracking camera keeps it near the centre), then
        # Ctrl + right drag
        geometry = x("getwindowgeometry", "--shell", window).stdout
        size = dict(line.split("=") for line in geometry.split())
        centre = (str(int(size["WIDTH"]) // 2), str(int(size["HEIGHT"]) // 2 + 10))
        for _ in range(6):  # UI events under a loaded CPU can be missed: the gesture again until the play logs it
            x("mousemove", "--window", window, *centre, "click", "--repeat", "2", "--delay", "100", "1")
            time.sleep(0.5)  # each step apart: the viewer's thread must see Ctrl before the button
            for step in (("keydown", "Control_L"), ("mousedown", "3"), *[("mousemove_relative", "15", "0")] * 6):
                x(*step)
                time.sleep(0.2)
            x("mouseup", "3")
            time.sleep(0.2)
            x("keyup", "Control_L")
            if "mouse perturbation of body" in log.read_text():
                break
        x("key", "--window", window, "Up")  # the kernel alone falls: the command ends a second later
        out, _ = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 0, log.read_text()[-2000:]
    result = _json(out)
    assert result["window"] is True and result["frames"] > 0
    assert result["key_pushes"] == 1 and result["pushes"] == 1  # the key's push reached the env's schedule
    assert result["perturbed_steps"] > 0  # the mouse's force reached the simulation
    assert result["sim_s"] > 0.5 and result["episode_length"] > 0  # the robot state advanced
    assert _drawn(_xwd_pixels(shot))  # not blank, not the bare UI: the scene


@pytest.mark.slow
def test_the_step_command_key_sets_the_kernels_command_like_the_config():
    """PageUp / PageDown write ``envs.base.STEP_COMMAND_KEY``: the kernel parameters are those of an env built with
    that command, for every parameter action (the walk scenario's range shifts with it)."""
    import jax.numpy as jnp

    from envs import registry

    command = (0.08, 0.0)
    live, built = registry.make_env("walk"), registry.make_env("walk", step_length_command=command)
    for a in (jnp.zeros(12), jnp.full(12, 0.5), jnp.full(12, -1.0)):
        got, want = live.kernel_params(a, jnp.asarray(command)), built.kernel_params(a)
        for name in got._fields:
            np.testing.assert_allclose(np.asarray(getattr(got, name)), np.asarray(getattr(want, name)), rtol=1e-6)
    assert float(live.kernel_params(jnp.zeros(12)).step_length[0]) != command[0]  # not the config's own
