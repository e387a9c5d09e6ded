#!/usr/bin/env bash
# One device call measuring GPU figures; each part runs under its own time limit so that a slow compile cannot
# swallow the rest, and writes its log to OUTDIR (each part writes one file, plus card.txt).
#   bash experiments/bench/gpu.sh OUTDIR [part ...]      parts: physics env kernel scenes train learn arms
# physics: the flat scene at 1024-16384; scenes: the other scenes at 8192 (compiles cost about 20 s each).
# Knobs (environment): PHYS_BATCHES PHYS_SCENES SCENE_BATCHES ENV_BATCHES KERNEL_BATCHES TRAIN_ENVS TRAIN_SYM LEARN_STEPS
#                      LEARN_S (seconds for each learning run), LEARN_SYMS (its ratios, default "0.5 0"), LEARN_SCENARIO
#                      (default l1), LEARN_ARGS
#                      (extra key=value for experiments.train, e.g. num_seeds=2); the deterministic evaluation of
#                      every seed after each run: EVAL_EPISODES (default 256, all at once; 0: no evaluation), EVAL_MAX_S
#                      (episode cap, default 20 s), EVAL_SEED (default 1000, apart from the training seeds), EVAL_S (the
#                      limit of each, default 100 s; "rest": the time left until CALL_S, default 585 s, after the
#                      script began; on an H100 256 episodes need more than 35 s, compile included), EVAL_CONCURRENT=1
#                      (every seed's evaluation at once); each evaluation's log in OUTDIR/eval_sym<ratio>_seed<i>.log;
#                      arms: ARMS, ARM_STEPS, ARM_S. Steps are policy steps (12.5M at the trainer's 50 Hz = 50M control
#                      steps, the paper's budget); a 200 Hz run or arm says env.action_repeat=1 and its own total_steps.
set -uo pipefail
eval_seed() {  # eval_seed RUN SEED_INDEX LIMIT_S LOG: the seed's deterministic policy on EVAL_EPISODES episodes at once
  # (with $frac set, the process gets that fraction of the card's memory; JAX's own default otherwise)
  timeout -k 10 "$3" ${frac:+env XLA_PYTHON_CLIENT_MEM_FRACTION=$frac} python3 -m experiments.evaluate path="$1" \
    seed_index="$2" episodes="${EVAL_EPISODES:-256}" eval_envs="${EVAL_EPISODES:-256}" seed="${EVAL_SEED:-1000}" \
    max_seconds="${EVAL_MAX_S:-20}" progress=false > "$4" 2>&1
}
report() {  # report SEED_INDEX RC LOG JSONL: the exit status, the summary and JSON lines, the JSON kept in JSONL
  echo "eval seed $1 rc=$2"; grep -v 'it/s\]$' "$3" | tail -2; grep '^{' "$3" >> "$4" || true
}
out=${1:?usage: bench/gpu.sh OUTDIR [part ...]}; shift
parts=${*:-physics env kernel}
mkdir -p "$out"
export XLA_FLAGS=${XLA_FLAGS:---xla_gpu_triton_gemm_any=true} PYTHONUNBUFFERED=1
{ date -u; nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv,noheader
  python3 -c 'import jax, mujoco; print("jax", jax.__version__, "mujoco", mujoco.__version__, jax.devices())'; } \
  2>&1 | tee "$out/card.txt"
for part in $parts; do
  echo "== $part $(date -u +%T)"
  case $part in
    physics) timeout 200 python3 -m experiments.bench.physics scenes="${PHYS_SCENES:-flat}" steps=100 \
               batches="${PHYS_BATCHES:-1024,4096,8192,16384}" 2>&1 | tee "$out/physics.log" ;;
    scenes)  timeout 120 python3 -m experiments.bench.physics scenes=uneven,tilt,rotate steps=100 \
               batches="${SCENE_BATCHES:-8192}" 2>&1 | tee "$out/scenes.log" ;;
    env)     timeout 150 python3 -m experiments.bench.env batches="${ENV_BATCHES:-4096,8192}" steps=50 \
               2>&1 | tee "$out/env.log" ;;
    kernel)  timeout 60 python3 -m experiments.bench.kernel batches="${KERNEL_BATCHES:-1024,4096,8192}" \
               2>&1 | tee "$out/kernel.log" ;;
    train)   timeout 420 python3 -m experiments.bench.train envs="${TRAIN_ENVS:-1024,4096,8192,16384}" \
               sym_ratio="${TRAIN_SYM:-0.5}" 2>&1 | tee "$out/train.log" ;;
    learn)   # per ratio of LEARN_SYMS: train (LEARN_ARGS, e.g. num_seeds=2) for LEARN_S seconds, evaluate every seed's
             # deterministic policy on EVAL_EPISODES episodes of its scenario; the runs' logs, CSVs and policies in one learn.tgz
             rm -rf /tmp/learn; mkdir -p /tmp/learn
             for sym in ${LEARN_SYMS:-0.5 0}; do
               run=/tmp/learn/${LEARN_SCENARIO:-l1}_sym$sym
               timeout -s INT -k 90 "${LEARN_S:-240}" python3 -m experiments.train scenario=${LEARN_SCENARIO:-l1} \
                 sym_ratio=$sym run_dir=$run \
                 stop_after_steps="${LEARN_STEPS:-12500000}" progress=false ${LEARN_ARGS:-} > $run.log 2>&1
               tail -3 $run.log
               # each run's logs, CSVs and policies come back in their own archive, written before the next run starts
               (cd /tmp/learn && tar czf "$out/learn_sym$sym.tgz" --exclude='env_state' --exclude='train_state' \
                  "$(basename $run)" "$(basename $run).log")
               seeds=$(python3 -c "import json,sys; print(json.load(open('$run/config.json')).get('num_seeds', 1))")
               [ "${EVAL_EPISODES:-256}" = 0 ] && seeds=0  # EVAL_EPISODES=0: no evaluation here (done elsewhere)
               limit=${EVAL_S:-100}  # rest: the time left until CALL_S (default 585) since this script began (meant
               [ "$limit" = rest ] && limit=$(( ${CALL_S:-585} - SECONDS ))  # for one ratio: the first takes it all)
               if [ "$seeds" -gt 0 ] && [ "$limit" -le 0 ]; then echo "no time left to evaluate"; seeds=0; fi
               [ "$seeds" -gt 0 ] && echo "evaluating $seeds seed(s), ${limit} s each"
               # each seed's log goes straight to OUTDIR (it comes back even when the call is cut); EVAL_CONCURRENT=1:
               # every seed's evaluation at once on the one card, its memory split between them
               frac=""
               [ "${EVAL_CONCURRENT:-0}" = 1 ] && [ "$seeds" -gt 0 ] && frac=$(python3 -c "print(round(0.9 / $seeds, 2))")
               pids=()
               for i in $(seq 0 $((seeds - 1))); do
                 eval_seed $run $i "$limit" "$out/eval_sym${sym}_seed$i.log" &
                 pids+=($!)
                 if [ "${EVAL_CONCURRENT:-0}" != 1 ]; then
                   wait "$!"; report $i $? "$out/eval_sym${sym}_seed$i.log" $run.eval.jsonl
                 fi
               done
               if [ "${EVAL_CONCURRENT:-0}" = 1 ]; then
                 for i in $(seq 0 $((seeds - 1))); do
                   wait "${pids[$i]}"; report $i $? "$out/eval_sym${sym}_seed$i.log" $run.eval.jsonl
                 done
               fi
             done
             (cd /tmp/learn && tar czf "$out/learn.tgz" --exclude='env_state' --exclude='train_state' .) ;;  # + evaluations
    arms)    # the learning ablation (docs/learning.md): per "name=key=value ..." entry of ARMS (entries split by ';'),
             # L1 sym 0.5, the GPU defaults (4096 envs per seed) with 2 seeds vmapped, ARM_STEPS steps per seed (the
             # LR schedule's length too), no evaluation or checkpoint inside; each arm's logs, CSVs and policies in
             # arm_<name>.tgz (evaluated on the CPU afterwards)
             rm -rf /tmp/arms; mkdir -p /tmp/arms
             IFS=';' read -ra specs <<< "${ARMS:?ARMS='B=init_std=0.2 ...;D=...'}"
             for spec in "${specs[@]}"; do
               name=${spec%%=*}; args=${spec#*=}; [ "$args" = "$spec" ] && args=""
               run=/tmp/arms/$name
               echo "-- arm $name: $args $(date -u +%T)"
               timeout -s INT -k 60 "${ARM_S:-240}" python3 -m experiments.train scenario=l1 sym_ratio=0.5 num_seeds=2 \
                 total_steps="${ARM_STEPS:-3750000}" eval_every=0 checkpoint_every=0 progress=false run_dir=$run \
                 $args > $run.log 2>&1
               echo "rc=$?"; tail -2 $run.log
               (cd /tmp/arms && tar czf "$out/arm_$name.tgz" --exclude='env_state' --exclude='train_state' \
                  "$name" "$name.log")
             done ;;
    *) echo "bench/gpu.sh: unknown part '$part'; allowed: physics env kernel scenes train learn arms" >&2; exit 2 ;;
  esac
done
