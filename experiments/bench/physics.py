"""Raw MJX physics throughput of each scene (no controller, no policy).

    python -m experiments.bench.physics                     # all scenes, batch 1024 4096 8192 16384
    python -m experiments.bench.physics batches=8 steps=20  # CPU smoke run

For each scene and batch size: one jitted ``vmap(scan(mjx.step))`` over ``steps`` physics steps from the
home pose (small random joint offsets), compile time measured apart, then the median of ``repeats`` timed
calls. Prints a table: physics steps/s, realtime factor (simulated seconds per wall second, summed over the
batch), compile time and the device. ``json=<file>`` also writes the rows to a file.
"""

from __future__ import annotations

import dataclasses
import json
import statistics
import sys
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
from mujoco import mjx

from envs import constants
from envs.base import home_pose
from experiments.common import cli, options
from ppo.settings import int_list, ints, names, setting, text

SCENES = tuple(constants.SCENE_XML)


def home_batch(m: mujoco.MjModel, batch: int, seed: int = 0) -> mjx.Data:  # mujoco C ext, no stubs  # pyright: ignore[reportAttributeAccessIssue]
    """``batch`` copies of the home pose with U(-0.02, 0.02) rad joint offsets, as one batched mjx.Data."""
    q0, ctrl0 = home_pose(m)
    rng = np.random.default_rng(seed)
    qpos = np.tile(q0, (batch, 1))
    qpos[:, 7:30] += rng.uniform(-0.02, 0.02, (batch, 23))
    d = mjx.make_data(m)
    return jax.vmap(lambda q: d.replace(qpos=q, ctrl=jnp.asarray(ctrl0, jnp.float32)))(jnp.asarray(qpos, jnp.float32))


def bench(scene: str, batch: int, steps: int, repeats: int) -> dict:
    m = mujoco.MjModel.from_xml_path(str(constants.SCENE_XML[scene]))  # mujoco C ext, no stubs  # pyright: ignore[reportAttributeAccessIssue]
    mx = mjx.put_model(m)

    def rollout(d):
        return jax.lax.scan(lambda d, _: (mjx.step(mx, d), None), d, None, length=steps)[0]

    fn = jax.jit(jax.vmap(rollout), donate_argnums=0)
    d = home_batch(m, batch)
    t0 = time.perf_counter()
    compiled = fn.lower(d).compile()
    compile_s = time.perf_counter() - t0
    d = jax.block_until_ready(compiled(d))  # warm-up
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        d = jax.block_until_ready(compiled(d))
        times.append(time.perf_counter() - t0)
    finite = bool(np.isfinite(np.asarray(d.qpos)).all())
    t = statistics.median(times)
    sps = batch * steps / t
    return {
        "scene": scene,
        "batch": batch,
        "steps": steps,
        "physics_steps_per_s": sps,
        "realtime_factor": sps * m.opt.timestep,
        "compile_s": compile_s,
        "call_s": t,
        "finite": finite,
        "device": jax.devices()[0].device_kind,
    }


@dataclasses.dataclass(frozen=True)
class Options:
    scenes: str = setting(",".join(SCENES), names(SCENES), "the scenes to time")
    batches: tuple[int, ...] = setting((1024, 4096, 8192, 16384), int_list(1), "batch sizes, one row each")
    steps: int = setting(200, ints(1), "physics steps per timed call")
    repeats: int = setting(3, ints(1), "timed calls per row (the median)")
    json: str = setting("", text("a file you can write (empty: none)"), "also write the rows to this file")


def defaults():
    return options.defaults(Options)


def prepare(args):
    if args.json:
        cli.out_file(args.json, "json")  # writable before any work
    return cli.split_list("scenes", args.scenes), tuple(args.batches)


def execute(a, prepared) -> int:
    scenes, batches = prepared
    rows = []
    for scene in scenes:
        for batch in batches:
            rows.append(bench(scene, batch, a.steps, a.repeats))
            r = rows[-1]
            print(
                f"  {scene:7s} batch {batch:6d}: {r['physics_steps_per_s']:12,.0f} steps/s "
                f"(compile {r['compile_s']:.1f} s)",
                flush=True,
            )
    if a.json:
        Path(a.json).parent.mkdir(parents=True, exist_ok=True)
        with open(a.json, "w") as f:
            json.dump(rows, f, indent=1)
    print(f"\nRaw MJX physics, device: {rows[0]['device']}, jax {jax.__version__}, mujoco {mujoco.__version__}")
    print("| scene | batch | physics steps/s | realtime factor | compile (s) | finite |")
    print("|---|---:|---:|---:|---:|---|")
    for r in rows:
        print(
            f"| {r['scene']} | {r['batch']} | {r['physics_steps_per_s']:,.0f} | {r['realtime_factor']:,.0f} | "
            f"{r['compile_s']:.1f} | {r['finite']} |"
        )
    return 0


def main(argv: list[str] | None = None) -> int:
    return cli.run(__doc__, Options, prepare, execute, argv)


if __name__ == "__main__":
    sys.exit(main())
