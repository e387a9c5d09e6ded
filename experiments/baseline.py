"""Kernel-only baseline: the gait kernel alone (no policy) walking in place on flat ground in MJX, with pushes.

Usage::

    python -m experiments.baseline scenario=l1 episodes=8 [max_seconds=60] [seed=0] [push_force_lo=500]
        [push_force_hi=850] [push_interval_lo=2.5] [push_interval_hi=3.0] [push_duration=0.025]

``scenario`` is any scenario env of ``envs.registry`` (``l1``, ``l2``, ``t1``, ``walk``, ``rotate``), run with zero
actions: no residuals, the kernel's default parameters. In ``l1`` (paper Section IV-A) every U(2.5, 3.0) s a 25 ms
force of U(500, 850) N is applied at the centre of mass of the torso body ``DWYTorso``, its direction uniform in the
horizontal plane; an episode ends when the pelvis drops below 0.35 m. The ``push_*`` keys override the env's push
config. ``scenario=none`` is the env-free kernel harness below on flat ground without pushes. Episodes run in
parallel (vmap); the mean episode duration is printed (the paper's kernel-only baseline: 3.47 s in L1, 1.51 s in
L2, 1.87 s in T1).

The env-free rollout functions here (``load_sim``, ``make_rollout``) are reused by tests/kernel/test_closed_loop.py.
"""

from __future__ import annotations

import dataclasses
import math
import sys
import time
from typing import NamedTuple

from typing import TYPE_CHECKING

import jax
import jax.numpy as jnp
import numpy as np

import kernel

if TYPE_CHECKING:  # MJX and the env sensors are imported lazily: bad CLI input must fail before MJX loads
    import mujoco
    from mujoco import mjx

    from envs.sensors import SceneIds

FALL_HEIGHT = 0.35  # [m] episode ends when the pelvis (Waist origin) drops below this


@dataclasses.dataclass(frozen=True)
class PushConfig:
    """Random pushes (paper L1 defaults): every U(interval) s a ``duration`` force of U(force) N, random heading."""

    interval_lo: float = 2.5  # [s]
    interval_hi: float = 3.0  # [s]
    force_lo: float = 500.0  # [N]
    force_hi: float = 850.0  # [N]
    duration: float = 0.025  # [s]
    enabled: bool = True


@dataclasses.dataclass(frozen=True)
class BaselineConfig:
    scenario: str = "l1"
    episodes: int = 8
    max_seconds: float = 60.0  # [s] maximum episode length
    seed: int = 0
    push_interval_lo: float = 2.5
    push_interval_hi: float = 3.0
    push_force_lo: float = 500.0
    push_force_hi: float = 850.0
    push_duration: float = 0.025
    chunk_seconds: float = 1.0  # [s] simulated per jitted call (progress-bar granularity)

    def push(self) -> PushConfig:
        return PushConfig(
            self.push_interval_lo,
            self.push_interval_hi,
            self.push_force_lo,
            self.push_force_hi,
            self.push_duration,
            enabled=self.scenario == "l1",
        )


class Sim(NamedTuple):
    """A loaded scene: MuJoCo model, its MJX copy, sensor ids, substeps per control period, initial data."""

    model: mujoco.MjModel
    mx: mjx.Model
    ids: SceneIds
    n_substeps: int
    torso_body: int
    data0: mjx.Data


def standing_qpos(model: "mujoco.MjModel", params: kernel.Params | None = None) -> np.ndarray:
    """Initial qpos: the kernel's standing posture, base lowered so the soles touch z = 0 (``envs.base``)."""
    from envs.base import standing_qpos as _standing_qpos

    return _standing_qpos(model, params)


def load_sim(scene: str = "flat", params: kernel.Params | None = None) -> Sim:
    """Load ``xml/scene_<scene>.xml`` and build the initial standing data (forwarded)."""
    import mujoco
    from mujoco import mjx

    from envs import constants as C
    from envs.sensors import SceneIds

    model = mujoco.MjModel.from_xml_path(str(C.SCENE_XML[scene]))
    n_sub = int(round(kernel.CONTROL_DT / model.opt.timestep))
    if abs(n_sub * model.opt.timestep - kernel.CONTROL_DT) > 1e-9:
        raise ValueError(f"timestep {model.opt.timestep} does not divide the control period {kernel.CONTROL_DT}")
    data = mujoco.MjData(model)
    data.qpos[:] = standing_qpos(model, params)
    data.ctrl[:] = data.qpos[7:]
    mujoco.mj_forward(model, data)
    mx = mjx.put_model(model)
    return Sim(model, mx, SceneIds.from_model(model), n_sub, model.body(C.TORSO_BODY).id, mjx.put_data(model, data))


class Carry(NamedTuple):
    """Per-episode rollout state (vmapped over episodes)."""

    data: mjx.Data
    kstate: kernel.State
    key: jax.Array
    t: jax.Array  # [s] simulated time
    alive: jax.Array  # bool
    duration: jax.Array  # [s] time alive so far (frozen at the fall)
    push_start: jax.Array  # [s] start of the next/current push
    push_force: jax.Array  # (3,) world-frame force of that push [N]


def _draw_push(key: jax.Array, now: jax.Array, cfg: PushConfig) -> tuple[jax.Array, jax.Array]:
    k1, k2, k3 = jax.random.split(key, 3)
    start = now + jax.random.uniform(k1, (), minval=cfg.interval_lo, maxval=cfg.interval_hi)
    mag = jax.random.uniform(k2, (), minval=cfg.force_lo, maxval=cfg.force_hi)
    ang = jax.random.uniform(k3, (), minval=0.0, maxval=2 * math.pi)
    return start, jnp.stack([mag * jnp.cos(ang), mag * jnp.sin(ang), 0.0])


def init_carry(sim: Sim, key: jax.Array, cfg: PushConfig, params: kernel.Params,
               push_start: jax.Array | None = None, push_force: jax.Array | None = None) -> Carry:
    """Initial carry of one episode. ``push_start``/``push_force`` override the first (random) push."""
    from envs.sensors import read_sensors

    sensors = read_sensors(sim.mx, sim.data0, sim.ids)
    kstate = kernel.init_state(sensors, params=params)
    key, sub = jax.random.split(key)
    start, force = _draw_push(sub, jnp.asarray(0.0), cfg)
    if push_start is not None:
        start, force = jnp.asarray(push_start, jnp.float32), jnp.asarray(push_force, jnp.float32)
    if not cfg.enabled:
        start = jnp.asarray(jnp.inf, jnp.float32)
    f32 = jnp.float32  # strong dtypes everywhere: the jitted chunk must not retrace on its own output
    return Carry(sim.data0, kstate, key, jnp.zeros((), f32), jnp.ones((), bool), jnp.zeros((), f32),
                 jnp.asarray(start, f32), jnp.asarray(force, f32))


def default_trace(data: mjx.Data, sensors: kernel.Sensors, kstate: kernel.State, targets: jax.Array):
    """Per-control-step record: pelvis height [m] and foot normal forces (2,) [N]."""
    return data.qpos[2], sensors.foot_force


def make_rollout(sim: Sim, cfg: PushConfig, n_steps: int, repeat_pushes: bool = True, trace_fn=default_trace):
    """Build ``rollout(carry, params) -> (carry, trace)``: ``n_steps`` control periods of kernel + physics (one scan).

    ``trace`` stacks ``trace_fn(data_after, sensors, kernel_state, targets)`` over the control steps (default: pelvis
    height and foot forces). After the push that ends at ``push_start + duration`` a new one is drawn if
    ``repeat_pushes``. Unbatched: vmap it over episodes.
    """
    from mujoco import mjx

    from envs.sensors import read_sensors

    dt = kernel.CONTROL_DT

    def substep(_, d):
        return mjx.step(sim.mx, d)

    def control_step(c: Carry, params: kernel.Params):
        sensors = read_sensors(sim.mx, c.data, sim.ids)
        q, kstate = kernel.step(params, c.kstate, sensors)
        pushing = (c.t >= c.push_start) & (c.t < c.push_start + cfg.duration - 1e-6)
        xfrc = c.data.xfrc_applied.at[sim.torso_body, :3].set(jnp.where(pushing, c.push_force, 0.0))
        d = c.data.replace(ctrl=q, xfrc_applied=xfrc)
        d = jax.lax.fori_loop(0, sim.n_substeps, substep, d)
        t = c.t + dt
        alive = c.alive & (d.qpos[2] > FALL_HEIGHT) & jnp.all(jnp.isfinite(d.qpos))
        key, sub = jax.random.split(c.key)
        new_start, new_force = _draw_push(sub, t, cfg)
        redraw = (t >= c.push_start + cfg.duration) & repeat_pushes
        c = Carry(
            d, kstate, key, t, alive, c.duration + dt * alive.astype(jnp.float32),
            jnp.where(redraw, new_start, c.push_start), jnp.where(redraw, new_force, c.push_force),
        )
        return c, trace_fn(d, sensors, kstate, q)

    def rollout(c: Carry, params: kernel.Params):
        return jax.lax.scan(lambda cc, _: control_step(cc, params), c, None, length=n_steps)

    return rollout


def run_baseline(cfg: BaselineConfig, progress: bool = True) -> np.ndarray:
    """Run ``cfg.episodes`` kernel-only episodes in parallel; returns their durations [s]."""
    from tqdm import tqdm

    params = kernel.default_params()
    sim = load_sim("flat", params)
    push = cfg.push()
    chunk = max(1, int(round(cfg.chunk_seconds / kernel.CONTROL_DT)))
    n_total = int(round(cfg.max_seconds / kernel.CONTROL_DT))
    keys = jax.random.split(jax.random.PRNGKey(cfg.seed), cfg.episodes)
    carry = jax.jit(jax.vmap(lambda k: init_carry(sim, k, push, params)))(keys)
    rollout = jax.jit(jax.vmap(make_rollout(sim, push, chunk), in_axes=(0, None)))
    done = 0
    with tqdm(total=n_total * kernel.CONTROL_DT, unit="sim s", disable=not progress, file=sys.stderr) as bar:
        while done < n_total:
            carry, _ = rollout(carry, params)
            done += chunk
            bar.update(chunk * kernel.CONTROL_DT)
            bar.set_postfix(alive=int(np.sum(np.asarray(carry.alive))))
            if not np.any(np.asarray(carry.alive)):
                break
    return np.minimum(np.asarray(carry.duration), cfg.max_seconds)


def run_env_baseline(cfg: BaselineConfig, progress: bool = True) -> np.ndarray:
    """Run ``cfg.episodes`` episodes of the scenario env with zero actions in parallel; returns durations [s]."""
    from tqdm import tqdm

    from envs.registry import make_env

    overrides = {}
    if cfg.scenario in ("l1", "l2", "walk"):
        overrides = {"push.interval": (cfg.push_interval_lo, cfg.push_interval_hi),
                     "push.force": (cfg.push_force_lo, cfg.push_force_hi), "push.duration": cfg.push_duration}
    env = make_env(cfg.scenario, **overrides)
    chunk = max(1, int(round(cfg.chunk_seconds / env.dt)))
    n_total = int(round(cfg.max_seconds / env.dt))
    zeros = jnp.zeros(env.action_size)

    def rollout(state, alive, steps):
        def body(c, _):
            s, alive, steps = c
            s = env.step(s, zeros)
            alive = alive & (s.done == 0)
            return (s, alive, steps + alive.astype(jnp.int32)), None
        return jax.lax.scan(body, (state, alive, steps), None, length=chunk)[0]

    rollout = jax.jit(jax.vmap(rollout))
    state = jax.jit(jax.vmap(env.reset))(jax.random.split(jax.random.PRNGKey(cfg.seed), cfg.episodes))
    alive = jnp.ones(cfg.episodes, bool)
    steps = jnp.zeros(cfg.episodes, jnp.int32)
    done = 0
    with tqdm(total=n_total * env.dt, unit="sim s", disable=not progress, file=sys.stderr) as bar:
        while done < n_total and bool(np.any(np.asarray(alive))):
            state, alive, steps = rollout(state, alive, steps)
            done += chunk
            bar.update(chunk * env.dt)
            bar.set_postfix(alive=int(np.sum(np.asarray(alive))))
    return np.minimum(np.asarray(steps) * env.dt, cfg.max_seconds)


def parse_args(argv: list[str]) -> BaselineConfig:
    """Parse ``key=value`` arguments into a BaselineConfig; raises ValueError naming the bad item."""
    fields = {f.name: f for f in dataclasses.fields(BaselineConfig)}
    values = {}
    for item in argv:
        if "=" not in item:
            raise ValueError(f"bad argument {item!r}: expected key=value")
        key, val = item.split("=", 1)
        if key not in fields:
            raise ValueError(f"unknown key {key!r} (known: {', '.join(fields)})")
        typ = type(getattr(BaselineConfig(), key))
        try:
            values[key] = typ(val)
        except ValueError:
            raise ValueError(f"bad value for {key}: {val!r} (expected {typ.__name__})") from None
    cfg = BaselineConfig(**values)
    from envs.registry import SCENARIOS

    if cfg.scenario not in SCENARIOS + ("none",):
        raise ValueError(f"bad value for scenario: {cfg.scenario!r} (expected one of {', '.join(SCENARIOS)}, none)")
    if cfg.episodes < 1 or cfg.max_seconds <= 0 or cfg.chunk_seconds <= 0:
        raise ValueError("episodes, max_seconds and chunk_seconds must be positive")
    if cfg.push_force_lo > cfg.push_force_hi or cfg.push_interval_lo > cfg.push_interval_hi:
        raise ValueError("push ranges must have lo <= hi")
    return cfg


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    try:
        cfg = parse_args(argv)
    except ValueError as err:
        print(f"experiments.baseline: {err}", file=sys.stderr)
        return 2
    t0 = time.time()
    durations = run_baseline(cfg) if cfg.scenario == "none" else run_env_baseline(cfg)
    print(f"device: {jax.devices()[0].device_kind}; scenario {cfg.scenario}; {cfg.episodes} episodes; "
          f"max {cfg.max_seconds:g} s; wall {time.time() - t0:.1f} s")
    print("episode durations [s]: " + " ".join(f"{d:.2f}" for d in durations))
    print(f"mean episode duration: {durations.mean():.2f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
