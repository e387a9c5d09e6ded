#!/usr/bin/env bash
# One device call measuring GPU figures; each part runs under its own time limit so that a slow compile cannot
# swallow the rest, and writes its log to OUTDIR (at most 8 files come back from a device call: learn writes 4,
# each other part 1, plus card.txt).
#   bash experiments/gpu_bench.sh OUTDIR [part ...]      parts: physics env kernel scenes train learn
# physics: the flat scene at 1024-16384; scenes: the other scenes at 8192 (compiles cost about 20 s each).
# Knobs (environment): PHYS_BATCHES PHYS_SCENES SCENE_BATCHES ENV_BATCHES KERNEL_BATCHES TRAIN_ENVS TRAIN_SYM LEARN_STEPS
#                      LEARN_S (seconds for the learning run), LEARN_ARGS (extra key=value for experiments.train) and
#                      EVAL_EPISODES (episodes of the deterministic evaluation after it).
set -uo pipefail
out=${1:?usage: gpu_bench.sh OUTDIR [part ...]}; shift
parts=${*:-physics env kernel}
mkdir -p "$out"
export XLA_FLAGS=${XLA_FLAGS:---xla_gpu_triton_gemm_any=true} PYTHONUNBUFFERED=1
{ date -u; nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv,noheader
  python3 -c 'import jax, mujoco; print("jax", jax.__version__, "mujoco", mujoco.__version__, jax.devices())'; } \
  2>&1 | tee "$out/card.txt"
for part in $parts; do
  echo "== $part $(date -u +%T)"
  case $part in
    physics) timeout 200 python3 -m experiments.bench_physics --scenes "${PHYS_SCENES:-flat}" --steps 100 \
               --batches "${PHYS_BATCHES:-1024,4096,8192,16384}" 2>&1 | tee "$out/physics.log" ;;
    scenes)  timeout 120 python3 -m experiments.bench_physics --scenes uneven,tilt,rotate --steps 100 \
               --batches "${SCENE_BATCHES:-8192}" 2>&1 | tee "$out/scenes.log" ;;
    env)     timeout 150 python3 -m experiments.bench_env --batches "${ENV_BATCHES:-4096,8192}" --steps 50 \
               2>&1 | tee "$out/env.log" ;;
    kernel)  timeout 60 python3 -m experiments.bench_kernel --batches "${KERNEL_BATCHES:-1024,4096,8192}" \
               2>&1 | tee "$out/kernel.log" ;;
    train)   timeout 420 python3 -m experiments.bench_train --envs "${TRAIN_ENVS:-1024,4096,8192,16384}" \
               --sym-ratio "${TRAIN_SYM:-0.5}" 2>&1 | tee "$out/train.log" ;;
    learn)   rm -rf /tmp/learn
             timeout -s INT "${LEARN_S:-420}" python3 -m experiments.train scenario=l1 sym_ratio=0.5 run_dir=/tmp/learn \
               stop_after_steps="${LEARN_STEPS:-50000000}" ${LEARN_ARGS:-} 2>&1 | tr '\r' '\n' | tee "$out/learn.log" \
               | grep -v 'step/s\]$' | tail -5
             cp /tmp/learn/metrics.csv /tmp/learn/learning_curve.png "$out/" 2>/dev/null
             # the deterministic policy of the last checkpoint on L1 (paper Table I); the kernel alone: experiments.baseline
             timeout 150 python3 -m experiments.evaluate path=/tmp/learn episodes="${EVAL_EPISODES:-256}" 2>&1 \
               | tr '\r' '\n' | grep -v 'it/s\]$' | tee "$out/eval.log" ;;
    *) echo "gpu_bench.sh: unknown part '$part'; allowed: physics env kernel scenes train learn" >&2; exit 2 ;;
  esac
done
