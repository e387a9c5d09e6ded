#!/usr/bin/env bash
# One device call measuring the GPU figures of the physics, env-step and kernel benchmarks.
#   bash experiments/gpu_bench.sh OUTDIR [part ...]     parts: physics env kernel train (default: physics env kernel)
# Each part runs under its own time limit so that a slow compile cannot swallow the rest; logs go to OUTDIR.
set -uo pipefail
out=${1:?usage: gpu_bench.sh OUTDIR [part ...]}; shift
parts=${*:-physics env kernel}
mkdir -p "$out"
export XLA_FLAGS=${XLA_FLAGS:---xla_gpu_triton_gemm_any=true} PYTHONUNBUFFERED=1
nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv,noheader | tee "$out/card.txt"
python3 -c 'import jax, mujoco; print("jax", jax.__version__, "mujoco", mujoco.__version__, jax.devices())' | tee -a "$out/card.txt"
for part in $parts; do
  case $part in
    physics)
      timeout 240 python3 -m experiments.bench_physics --scenes flat --batches 1024,4096,8192,16384 --steps 100 \
        --json "$out/physics_flat.json" 2>&1 | tee "$out/physics.log"
      timeout 150 python3 -m experiments.bench_physics --scenes uneven,tilt,rotate --batches 8192 --steps 100 \
        --json "$out/physics_other.json" 2>&1 | tee -a "$out/physics.log" ;;
    env)    timeout 200 python3 -m experiments.bench_env --batches 4096,8192 --steps 50 2>&1 | tee "$out/env.log" ;;
    kernel) timeout 90 python3 -m experiments.bench_kernel 2>&1 | tee "$out/kernel.log" ;;
    train)  timeout 420 python3 -m experiments.bench_train 2>&1 | tee "$out/train.log" ;;
    *) echo "gpu_bench.sh: unknown part '$part'; allowed: physics env kernel train" >&2; exit 2 ;;
  esac
done
