"""Watch a policy (or the kernel alone) in MuJoCo's interactive viewer and push it yourself.

    python -m experiments.play path=policies/<name>                   # a policy folder, a run, <run>@<i>
    python -m experiments.play path=baseline scenario=l2              # the gait kernel alone on uneven ground
    python -m experiments.play path=runs/walk_k2@1 scenario=walk      # PageUp / PageDown change the step length
    python -m experiments.play path=baseline headless=true seconds=10 events=2.0:up   # no window: one JSON line

One env, played in real time on the CPU. Physics: the training env's own step (``envs.base.ComanEnv.step``: MJX,
the gait kernel and the deterministic policy, jitted for one env), so that ``headless=true`` plays the same episode
as ``experiments.evaluate episodes=1 eval_envs=1`` with the same ``seed`` and ``max_seconds`` (within round-off).
The overlay shows the realtime factor (simulated over wall-clock seconds; the loop waits when it runs ahead).

Keys in the window (besides the viewer's own: double-click selects a body, Ctrl + right drag pulls it, Ctrl + left
drag turns it; that force reaches the simulation every step, ``mujoco.mjv_applyPerturbForce``):

    Up / Down / Left / Right   a paper push (850 N for 25 ms at the torso centre) along the camera's forward / back /
                               left / right (headless: the robot's heading frame)
    Space                      pause          Backspace   a new episode (the next reset key)
    Home                       policy on / off (off: the kernel alone, zero actions)
    End                        the scenario's own push schedule on / off
    PageUp / PageDown          step-length command +1 cm / -1 cm (walk)

``seconds`` (simulated) ends the command after that long or a second after a fall, also with a window; without it
the window plays episode after episode (after a fall, the next one a second later) until it is closed. Either way
the command ends with one JSON line: the realtime factor, the pushes (scheduled and by key) and the falls within
1.5 s of one, NNI, the episode's outcome. ``events=t:key,...`` presses keys at simulated times (the names above in
lower case: up, down, left, right, policy, schedule, pageup, pagedown).

Bad input (a path, a scenario, no display, no OpenGL) is one line on stderr and exit code 2.
"""

from __future__ import annotations

import dataclasses
import json
import os
import queue
import sys
import threading
import time
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any, ClassVar, cast

import jax
import jax.numpy as jnp
import ml_collections
import numpy as np

import kernel
from envs import base as env_base
from envs import pushes as push_lib
from envs import registry
from experiments.common import cli, options
from experiments.common import models as model_lib
from experiments.common import run_config as cfg_lib
from experiments.common.run_config import ConfigError
from ppo import evaluation
from ppo.settings import boolean, setting, text

if TYPE_CHECKING:
    from envs.base import ComanEnv

PUSH_FORCE_N = 850.0  # the paper's push (Sec. IV-A: the largest of L1's U(500, 850) N), for 25 ms at the torso
STEP_COMMAND_DELTA_M = 0.01  # PageUp / PageDown
# GLFW key codes (the viewer's key_callback) -> names
KEYS = {265: "up", 264: "down", 263: "left", 262: "right", 32: "pause", 259: "reset", 268: "policy", 269: "schedule",
        266: "pageup", 267: "pagedown"}  # fmt: skip
EVENT_KEYS = ("up", "down", "left", "right", "policy", "schedule", "pageup", "pagedown")
PUSH_ANGLE_DEG = {"up": 0.0, "left": 90.0, "down": 180.0, "right": 270.0}  # from the reference heading
NEVER = 2**30  # a push onset that never comes (the schedule switched off)
REALTIME_WINDOW_S = 2.0  # the overlay's realtime factor: over the last this many wall-clock seconds


@dataclasses.dataclass(frozen=True)
class Options:
    ENV: ClassVar[bool] = True
    path: str = options.path()
    seed_index: int = options.seed_index()
    scenario: str = options.scenario_or_run()
    seed: int = setting(
        0, options.SEED, "the first episode's reset key (experiments.evaluate's seed); the next takes +1"
    )
    headless: bool = setting(False, boolean(), "no window, as fast as the CPU plays (scripts, tests)")
    seconds: float = setting(
        0.0,
        options.NON_NEGATIVE,
        "simulated seconds before the command ends (0: until the window closes; headless: 10)",
    )
    events: str = setting(
        "",
        text("t:key,... with t >= 0 [s] and a key of " + ", ".join(EVENT_KEYS)),
        "keys pressed at simulated times (scripts, headless)",
    )
    compilation_cache: str = options.compilation_cache()


def defaults():
    return options.defaults(Options)


def parse_events(raw: str) -> list[tuple[float, str]]:
    """``"2.0:up,5:policy"`` -> ``[(2.0, 'up'), (5.0, 'policy')]`` sorted by time; bad entries raise ConfigError."""
    events = []
    for entry in filter(None, (e.strip() for e in str(raw).split(","))):
        t, sep, key = entry.partition(":")
        try:
            when = float(t)
        except ValueError:
            when = -1.0
        if not sep or when < 0 or key not in EVENT_KEYS:
            raise ConfigError(
                f"events entry {entry!r} is not t:key; allowed: t >= 0 [s] and a key of {', '.join(EVENT_KEYS)}"
            )
        events.append((when, key))
    return sorted(events)


def prepare(args: ml_collections.ConfigDict):
    events = parse_events(args.events)
    model = model_lib.load(args.path, args.seed_index)
    scenario = args.scenario or model.scenario
    if scenario not in registry.ROBOT_SCENARIOS:
        raise ConfigError(f"scenario={scenario!r} cannot be played; allowed: {', '.join(registry.ROBOT_SCENARIOS)}")
    overrides = cfg_lib.env_overrides(args)
    env = cast("ComanEnv", model.env(scenario, overrides))  # a robot scenario (checked above)
    schedule = bool(env.config.push.enabled)
    if not schedule:  # the keys' pushes go through the push schedule: built in, its random onsets never come
        overrides = {**overrides, "push.enabled": True}
        env = model.env(scenario, overrides)
    if not args.headless:
        check_display()
    key = model_lib.player_key(model, scenario, overrides, 1, 0.0, False, "play")  # what its compile depends on
    return model, env, scenario, events, schedule, key


def check_display() -> None:
    """ConfigError unless a window with an OpenGL context can open here (before anything is compiled)."""
    if sys.platform.startswith("linux") and not os.environ.get("DISPLAY") and not os.environ.get("WAYLAND_DISPLAY"):
        raise ConfigError("no display: DISPLAY is not set; allowed: an X server (e.g. xvfb-run) or headless=true")
    try:
        import glfw
    except (ImportError, OSError) as e:  # the GLFW library (or the OpenGL one it loads) is missing
        raise ConfigError(f"no OpenGL window possible: {str(e).splitlines()[0]}; allowed: headless=true") from None
    glfw.set_error_callback(lambda *_: None)
    if not glfw.init():
        display = os.environ.get("DISPLAY")
        raise ConfigError(
            f"no display: GLFW cannot open DISPLAY={display!r}; allowed: a running X server or headless=true"
        )
    try:
        glfw.window_hint(glfw.VISIBLE, glfw.FALSE)
        window = glfw.create_window(16, 16, "check", None, None)
        if not window:
            raise ConfigError("no OpenGL context on this display (Linux: Mesa's libglx-mesa0); allowed: headless=true")
        glfw.destroy_window(window)
    finally:
        glfw.terminate()


_PLAYERS: dict[str, Any] = {}


def _make_player(model: model_lib.Model, env):
    base_act = model.act(env)

    def act(args, obs, key):  # args = (the model's act_args, policy on: 1 or 0)
        inner, on = args
        a, extra = base_act(inner, obs, key)
        return jnp.where(on > 0, a, 0.0), extra

    player = evaluation.make_player(env, act, 1, 1, record=lambda state, action: {"action": action})
    return player, jax.jit(env.kernel_params)


class Player:
    """One env, stepped one policy step per call of ``tick`` (jitted for one env: ``ppo.evaluation.make_player``
    with one env and one-step chunks), with the controls of the keys applied to its state between steps."""

    def __init__(self, model: model_lib.Model, env, seed: int, schedule: bool, key: str):
        self.model, self.env, self.seed = model, env, seed
        self.dt = float(env.dt)
        self.control_dt = float(env.control_dt)
        if key not in _PLAYERS:  # one compile per process for every model of one architecture and env
            _PLAYERS[key] = _make_player(model, env)
        self.player, self.kernel_params = _PLAYERS[key]
        self.nbody = env.mj_model.nbody
        self.push_cfg = env.config.push
        self.duration_steps = int(round(float(self.push_cfg.duration) / self.control_dt))
        self.command = np.asarray(env.config.step_length_command, np.float32)
        self.policy_on = True
        self.schedule_available = schedule  # the scenario's own random pushes (T1 and rotate have none)
        self.schedule_on = schedule
        self.episode = 0
        self.carry: Any = None  # player.init's evaluation.EpisodeCarry from reset() on (jitted: untyped)
        self._last_record = None  # the last step's action, read by the overlay only (no host read per step)
        self._pulling = False  # a non-zero perturbation is in the state (else a zero one is: nothing to send)

    def reset(self, max_steps: int) -> None:
        overrides = {
            env_base.USER_FORCE_KEY: jnp.zeros((1, self.nbody, 6), jnp.float32),
            env_base.STEP_COMMAND_KEY: jnp.asarray(self.command)[None],
        }
        key = jax.random.fold_in(jax.random.PRNGKey(self.seed), self.episode)  # experiments.evaluate's round key
        self.carry = self.player.init(self.act_args, key, max_steps, overrides)
        self._pulling = False
        if not self.schedule_on:
            self._edit_push(next_onset=NEVER)

    @property
    def act_args(self):
        return (self.model.act_args, jnp.float32(1.0 if self.policy_on else 0.0))

    def tick(self, user_force: np.ndarray | None = None) -> None:
        """One policy step; ``user_force`` [nbody, 6] (the viewer's perturbation) is sent only while it or the
        last one is non-zero (the state keeps it between steps)."""
        pulling = user_force is not None and bool(np.any(user_force))
        if pulling or self._pulling:
            force = user_force if pulling else np.zeros((self.nbody, 6), np.float32)
            self._edit_info(**{env_base.USER_FORCE_KEY: jnp.asarray(force, jnp.float32)[None]})
        self._pulling = pulling
        self.carry, self._last_record = self.player.advance(self.act_args, self.carry)

    # ---- the keys ---------------------------------------------------------------------------------------------
    def push(self, direction: str, heading_deg: float) -> None:
        """A PUSH_FORCE_N push for the schedule's duration from the next control step, ``direction`` relative to
        ``heading_deg`` (the camera's azimuth, or the robot's yaw): counted like a scheduled one."""
        angle = np.deg2rad(heading_deg + PUSH_ANGLE_DEG[direction])
        force = PUSH_FORCE_N * np.array([np.cos(angle), np.sin(angle), 0.0], np.float32)
        push = self.carry.state.info["push"]
        step = self.carry.state.info["step"]
        self._edit_info(
            push=push._replace(
                start=step + 0,  # a buffer of its own (the step advance donates every leaf)
                end=step + self.duration_steps,
                force=jnp.asarray(force)[None],
                count=push.count + 1,
            )
        )

    def toggle_schedule(self) -> None:
        self.schedule_on = not self.schedule_on and self.schedule_available
        step = self.carry.state.info["step"]
        first = int(round(float(self.push_cfg.interval[0]) / self.control_dt))
        self._edit_push(next_onset=step + first if self.schedule_on else NEVER)

    def change_command(self, delta: float) -> None:
        self.command = self.command + np.array([delta, 0.0], np.float32)
        self._edit_info(**{env_base.STEP_COMMAND_KEY: jnp.asarray(self.command)[None]})

    def _edit_push(self, **fields) -> None:
        push = self.carry.state.info["push"]
        shape = push.next_onset.shape
        self._edit_info(
            push=push._replace(**{k: jnp.broadcast_to(jnp.asarray(v, jnp.int32), shape) for k, v in fields.items()})
        )

    def _edit_info(self, **entries) -> None:
        state = self.carry.state
        self.carry = self.carry._replace(state=state.replace(info={**state.info, **entries}))

    # ---- what the overlay and the JSON line read ------------------------------------------------------------------
    def read(self) -> dict[str, Any]:
        c = jax.device_get(
            {
                "t": self.carry.t,
                "alive": self.carry.alive,
                "length": self.carry.length,
                "ret": self.carry.ret,
                "nni_sum": self.carry.sums["nni"],
                "push_falls": self.carry.sums["push_falls"],
                "nni": self.carry.state.metrics["nni"],
                "pushes": self.carry.state.info["push"].count,
                "push_start": self.carry.state.info["push"].start,
                "step": self.carry.state.info["step"],
                "qpos": self.carry.state.pipeline_state.qpos,
                "qvel": self.carry.state.pipeline_state.qvel,
                "yaw": self.carry.state.info["sensors"].torso_rpy[..., 2],
                "max_steps": self.carry.max_steps,
            }
        )
        out = {k: np.asarray(v)[0] if np.ndim(v) else np.asarray(v) for k, v in c.items()}
        length = float(out["length"])
        since_push_s = (out["step"] - out["push_start"]) * self.control_dt
        pending = int(out["pushes"] > 0 and out["alive"] > 0 and since_push_s <= push_lib.FALL_WINDOW_S)
        out.update(
            sim_s=length * self.dt,
            # ended before the cap (alive drops to 0 one step after the cap too)
            fell=bool(out["alive"] == 0 and length < int(out["max_steps"])),
            nni_mean=float(out["nni_sum"]) / max(length, 1.0),
            pushes_survived=int(out["pushes"]) - int(out["push_falls"]) - pending,
        )
        return out

    def params_now(self) -> dict[str, np.ndarray]:
        if self._last_record is None:
            return self.params_default()
        action = np.asarray(self._last_record["action"])[0, 0]
        return self._params(np.clip(action, -1.0, 1.0)[env_base.mirror.PARAMS])

    def params_default(self) -> dict[str, np.ndarray]:
        return self._params(np.zeros(env_base.mirror.PARAMS.stop - env_base.mirror.PARAMS.start, np.float32))

    def _params(self, a) -> dict[str, np.ndarray]:
        p = jax.device_get(self.kernel_params(jnp.asarray(a), jnp.asarray(self.command)))
        return {name: np.asarray(getattr(p, name)) for name in kernel.MODULATED_FIELDS}


def execute(args: ml_collections.ConfigDict, prepared) -> int:
    model, env, scenario, events, schedule, key = prepared
    cfg_lib.enable_compilation_cache(args.compilation_cache)
    seconds = float(args.seconds) or (10.0 if args.headless else 0.0)
    max_steps = int(round(seconds / env.dt)) if seconds else NEVER
    player = Player(model, env, int(args.seed), schedule, key)
    print(f"compiling the env step for one env on the CPU ({scenario}): about a minute the first time", file=sys.stderr)
    t0 = time.perf_counter()
    player.reset(max_steps)
    player.tick()  # the compile (this first step is played again below)
    player.reset(max_steps)
    jax.block_until_ready(player.carry.t)
    print(f"compiled in {time.perf_counter() - t0:.0f} s", file=sys.stderr)
    if args.headless:
        summary = _headless(player, max_steps, events)
    else:
        summary = _windowed(player, max_steps, events)
    physics = "mjx: the training env's step, jitted for one env on the CPU"
    summary = {"path": args.path, "scenario": scenario, "seed": int(args.seed), "physics": physics, **summary}
    print(json.dumps(summary))
    return 0


def _outcome(player: Player, wall_s: float, sim_total_s: float, extra: dict) -> dict:
    r = player.read()
    return {
        "episodes": player.episode + 1,
        "sim_s": round(sim_total_s, 4),
        "wall_s": round(wall_s, 3),
        "realtime_factor": round(sim_total_s / wall_s, 3) if wall_s > 0 else None,
        "episode_length": int(r["length"]),
        "episode_return": float(r["ret"]),
        "episode_s": round(float(r["sim_s"]), 4),
        "fell": r["fell"],
        "pushes": int(r["pushes"]),
        "push_falls": int(r["push_falls"]),
        "pushes_survived": int(r["pushes_survived"]),
        "nni_mean": round(float(r["nni_mean"]), 6),
        "torso_xyz": [round(float(x), 4) for x in r["qpos"][:3]],
        **extra,
    }


def _press(player: Player, key: str, heading_deg: float) -> None:
    if key in PUSH_ANGLE_DEG:
        player.push(key, heading_deg)
    elif key == "policy":
        player.policy_on = not player.policy_on
    elif key == "schedule":
        player.toggle_schedule()
    elif key in ("pageup", "pagedown"):
        player.change_command(STEP_COMMAND_DELTA_M if key == "pageup" else -STEP_COMMAND_DELTA_M)


def _headless(player: Player, max_steps: int, events: list[tuple[float, str]]) -> dict:
    """As fast as the CPU plays, one episode (to its fall or ``seconds``)."""
    pending, key_pushes, t0, steps = list(events), 0, time.perf_counter(), 0
    while steps < max_steps:
        while pending and pending[0][0] <= steps * player.dt + 1e-9:
            _, key = pending.pop(0)
            key_pushes += key in PUSH_ANGLE_DEG
            _press(player, key, float(np.rad2deg(player.read()["yaw"])))
        player.tick()
        steps += 1
        if steps % 25 == 0 and float(jax.device_get(player.carry.alive)[0]) == 0:
            break
    jax.block_until_ready(player.carry.t)
    wall = time.perf_counter() - t0
    r = player.read()
    return _outcome(player, wall, float(r["sim_s"]), {"key_pushes": key_pushes, "window": False})


def _windowed(player: Player, max_steps: int, events: list[tuple[float, str]]) -> dict:
    import mujoco
    import mujoco.viewer

    m = player.env.mj_model
    d = mujoco.MjData(m)  # mujoco C ext, no stubs  # pyright: ignore[reportAttributeAccessIssue]
    keys: queue.Queue[str] = queue.Queue()
    on_key = lambda code: keys.put(KEYS[code]) if code in KEYS else None  # called on the viewer's thread
    viewer = mujoco.viewer.launch_passive(m, d, key_callback=on_key, show_left_ui=False, show_right_ui=False)
    with viewer.lock():  # a camera that follows the torso, from the front left and a little above
        viewer.cam.type = mujoco.mjtCamera.mjCAMERA_TRACKING  # mujoco C ext, no stubs  # pyright: ignore[reportAttributeAccessIssue]
        viewer.cam.trackbodyid = player.env.ids.torso_body
        viewer.cam.distance, viewer.cam.azimuth, viewer.cam.elevation = 2.2, 150.0, -12.0
    print("viewer open: arrows push, Space pauses, Backspace resets, Home policy, End schedule", file=sys.stderr)
    defaults = player.params_default()
    overlay = _Overlay(viewer)
    pending, key_pushes, paused, sim_total, frames = list(events), 0, False, 0.0, 0
    steps_in_episode, fell_at = 0, None
    recent: list[tuple[float, float]] = []  # (wall, sim) for the overlay's factor
    sync_every = max(1, int(round((1 / 60) / player.dt)))  # the window at about 60 Hz at most
    t_start, paused_s, tick_s, viewer_s, perturbed, pulling = time.perf_counter(), 0.0, 0.0, 0.0, 0, False
    while viewer.is_running():
        while not keys.empty():
            key = keys.get()
            if key == "pause":
                paused = not paused
            elif key == "reset":
                player.episode += 1
                player.reset(max_steps)
                steps_in_episode, fell_at = 0, None
            else:
                key_pushes += key in PUSH_ANGLE_DEG
                _press(player, key, float(viewer.cam.azimuth))
        while pending and pending[0][0] <= sim_total + 1e-9:
            key_pushes += pending[0][1] in PUSH_ANGLE_DEG
            _press(player, pending.pop(0)[1], float(viewer.cam.azimuth))
        if paused:
            t0 = time.perf_counter()
            viewer.sync()
            time.sleep(0.02)
            paused_s += time.perf_counter() - t0
            continue
        t0 = time.perf_counter()
        with viewer.lock():  # the viewer's mouse perturbation, as its own physics loop applies it
            d.xfrc_applied[:] = 0.0
            mujoco.mjv_applyPerturbForce(m, d, viewer.perturb)  # mujoco C ext, no stubs  # pyright: ignore[reportAttributeAccessIssue]
            user = d.xfrc_applied.copy()
        if np.any(user) and not pulling:  # a log line per pull (the tests wait for it)
            body = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, int(viewer.perturb.select))  # mujoco C ext, no stubs  # pyright: ignore[reportAttributeAccessIssue]
            print(f"mouse perturbation of body {body}", file=sys.stderr)
        pulling = bool(np.any(user))
        perturbed += pulling
        t1 = time.perf_counter()
        player.tick(user)
        t2 = time.perf_counter()
        tick_s += t2 - t1
        viewer_s += t1 - t0
        steps_in_episode += 1
        sim_total += player.dt
        if steps_in_episode % sync_every == 0:
            r = player.read()
            t0 = time.perf_counter()
            with viewer.lock():
                d.qpos[:], d.qvel[:] = r["qpos"], r["qvel"]
                mujoco.mj_forward(m, d)  # mujoco C ext, no stubs  # pyright: ignore[reportAttributeAccessIssue]
            now = t0 - paused_s
            recent = [(w, x) for w, x in recent if now - w <= REALTIME_WINDOW_S] + [(now, sim_total)]
            span = recent[-1][0] - recent[0][0]
            factor = (recent[-1][1] - recent[0][1]) / span if span > 0 else 0.0
            overlay.show(_overlay(player, r, factor, defaults, paused))
            viewer.sync()
            viewer_s += time.perf_counter() - t0
            frames += 1
            if r["alive"] == 0 and fell_at is None:
                fell_at = time.perf_counter()
        if max_steps < NEVER and sim_total >= max_steps * player.dt - 1e-9:
            break
        if fell_at is not None and time.perf_counter() - fell_at > 1.0:  # a fall: the next episode after a second
            if max_steps < NEVER:
                break
            player.episode += 1
            player.reset(max_steps)
            steps_in_episode, fell_at = 0, None
        ahead = sim_total - (time.perf_counter() - t_start - paused_s)  # real time at most: wait when ahead
        if ahead > 0:
            time.sleep(ahead)
    jax.block_until_ready(player.carry.t)
    wall = time.perf_counter() - t_start - paused_s
    overlay.stop()
    viewer.close()
    # the window's thread tears its OpenGL context down after close(); an interpreter that exits first crashes in it
    for thread in threading.enumerate():
        if "_launch_internal" in thread.name:
            thread.join(timeout=10.0)
    extra = {"key_pushes": key_pushes, "window": True, "frames": frames, "perturbed_steps": perturbed}
    extra.update(physics_s=round(tick_s, 3), viewer_s=round(viewer_s, 3))
    return _outcome(player, wall, sim_total, extra)


class _Overlay:
    """The viewer's text overlay, set from a thread of its own: ``Handle.set_texts`` waits for the window's next
    frame (120 ms with Mesa's software renderer), which the physics loop must not."""

    def __init__(self, viewer, period_s: float = 0.2):
        self._viewer, self._period = viewer, period_s
        self._texts, self._done = None, threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def show(self, texts) -> None:
        self._texts = texts

    def stop(self) -> None:
        self._done.set()
        self._thread.join(timeout=2.0)

    def _run(self) -> None:
        while not self._done.wait(self._period):
            texts, self._texts = self._texts, None
            if texts is not None and self._viewer.is_running():
                self._viewer.set_texts(texts)


def _overlay(player: Player, r: dict, factor: float, defaults: dict, paused: bool):
    import mujoco

    left = ["time", "real time", "pushes", "NNI now / mean", "policy", "push schedule"]
    right = [
        f"{r['sim_s']:.2f} s" + (" (paused)" if paused else "") + (" FELL" if r["alive"] == 0 else ""),
        f"x{factor:.2f}",
        f"{int(r['pushes'])} ({int(r['pushes_survived'])} survived)",
        f"{float(r['nni']):.3f} / {r['nni_mean']:.3f}",
        "on" if player.policy_on else "off (kernel alone)",
        "on" if player.schedule_on else "off",
    ]
    if np.any(player.command != 0) or player.env.config.step_length_command != (0.0, 0.0):
        left.append("step command")
        right.append(f"{player.command[0]:+.2f} m")
    now = player.params_now()
    names, values = [], []
    for name, v in now.items():
        v0 = defaults[name]
        for i, (x, x0) in enumerate(zip(np.ravel(v), np.ravel(v0))):
            names.append(f"{name}[{i}]" if np.size(v) > 1 else name)
            values.append(f"{x:+.3f} ({x0:+.3f})")
    font, grid = mujoco.mjtFontScale, mujoco.mjtGridPos  # mujoco C ext, no stubs  # pyright: ignore[reportAttributeAccessIssue]
    return [
        (font.mjFONTSCALE_150, grid.mjGRID_TOPLEFT, "\n".join(left), "\n".join(right)),
        (font.mjFONTSCALE_100, grid.mjGRID_TOPRIGHT, "kernel parameter\n" + "\n".join(names),
         "now (default)\n" + "\n".join(values)),
    ]  # fmt: skip


def main(argv: Sequence[str] | None = None) -> int:
    return cli.run(__doc__, Options, prepare, execute, argv)


if __name__ == "__main__":
    sys.exit(main())
