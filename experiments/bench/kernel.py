"""Time the gait kernel's ``step`` alone, vmapped over a batch of envs.

Usage::

    python -m experiments.bench.kernel [batches=1024,4096,8192] [repeats=20] [steps=10]

For each batch size: jit a ``lax.scan`` of ``steps`` kernel steps over a vmapped batch (random sensors around the
standing pose, random phases), warm up, then time ``repeats`` calls with ``block_until_ready`` and report the
median. Prints the device, and per batch the microseconds per env step and per batched kernel call.
On CPU use a small batch, e.g. ``batches=64``.
"""

from __future__ import annotations

import dataclasses
import sys
import time

import jax
import jax.numpy as jnp
import numpy as np

import kernel
from experiments.common import cli, options
from ppo.settings import int_list, ints, setting


def random_inputs(batch: int, key: jax.Array) -> tuple[kernel.Params, kernel.State, kernel.Sensors]:
    """A batch of default params, randomly phased states and sensors near the standing pose."""
    k1, k2, k3, k4 = jax.random.split(key, 4)
    params = jax.tree.map(lambda x: jnp.broadcast_to(x, (batch,) + x.shape), kernel.default_params())
    half = 0.085
    feet = jnp.array([[0.0, -half, 0.0], [0.0, half, 0.0]])
    sensors = kernel.Sensors(
        torso_rpy=0.02 * jax.random.normal(k1, (batch, 3)),
        torso_gyro=0.1 * jax.random.normal(k2, (batch, 3)),
        com_pos=jnp.array([0.02, 0.0, 0.49]) + 0.01 * jax.random.normal(k3, (batch, 3)),
        com_vel=0.05 * jax.random.normal(k4, (batch, 3)),
        foot_pos=jnp.broadcast_to(feet, (batch, 2, 3)),
        foot_force=jnp.full((batch, 2), 150.0),
        joint_pos=jnp.broadcast_to(kernel.standing_targets(), (batch, 23)),
    )
    phase = jax.random.uniform(k1, (batch,))
    left = jax.random.bernoulli(k2, 0.5, (batch,))
    state = jax.vmap(lambda s, p, left_first: kernel.init_state(s, phase=p, first_swing_left=left_first))(
        sensors, phase, left
    )
    return params, state, sensors


def bench(batch: int, steps: int, repeats: int) -> tuple[float, float]:
    """Median wall time of one batched kernel call [s] and per env step [s]."""
    params, state, sensors = random_inputs(batch, jax.random.PRNGKey(batch))
    vstep = jax.vmap(kernel.step)

    @jax.jit
    def run(state):
        def body(s, _):
            q, s = vstep(params, s, sensors)
            return s, q[:, 0]

        return jax.lax.scan(body, state, None, length=steps)

    jax.block_until_ready(run(state))  # compile + warm-up
    jax.block_until_ready(run(state))
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        jax.block_until_ready(run(state))
        times.append(time.perf_counter() - t0)
    per_call = float(np.median(times)) / steps
    return per_call, per_call / batch


@dataclasses.dataclass(frozen=True)
class Options:
    batches: tuple[int, ...] = setting((1024, 4096, 8192), int_list(1), "batch sizes, one row each")
    repeats: int = setting(20, ints(1), "timed calls per row (the median)")
    steps: int = setting(10, ints(1), "kernel steps per timed call (lax.scan)")


def defaults():
    return options.defaults(Options)


def prepare(args):
    return tuple(args.batches)


def execute(args, batches) -> int:
    dev = jax.devices()[0]
    print(f"device: {dev.platform} {dev.device_kind}  (median of {args.repeats}, {args.steps} steps per call)")
    print(f"{'batch':>8} {'us/env step':>12} {'ms/batch call':>14} {'env steps/s':>12}")
    for b in batches:
        per_call, per_env = bench(b, args.steps, args.repeats)
        print(f"{b:>8} {per_env * 1e6:>12.3f} {per_call * 1e3:>14.3f} {1.0 / per_env:>12.3g}")
    return 0


def main(argv: list[str] | None = None) -> int:
    return cli.run(__doc__, Options, prepare, execute, argv)


if __name__ == "__main__":
    sys.exit(main())
