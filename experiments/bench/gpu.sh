#!/usr/bin/env bash
# One device call measuring GPU figures; each part runs under its own time limit so that a slow compile cannot
# swallow the rest, and writes its log to OUTDIR (each part writes one file, plus card.txt).
#   bash experiments/bench/gpu.sh OUTDIR [part ...]      parts: physics env kernel scenes train learn arms side evaluate
#                                                         evaluations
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
#                      arms: ARMS, ARM_STEPS, ARM_S; side: ARMS, SIDE_STEPS, SIDE_S, RESUME (its own comment below). Steps are policy steps (12.5M at the trainer's 50 Hz = 50M control
#                      steps, the paper's budget); a 200 Hz run or arm says env.action_repeat=1 and its own total_steps.
#                      CARD_SHARE: the fraction of the card's memory that this script's processes divide between them
#                      (each of N side by side gets CARD_SHARE/N; one alone all of it); unset: 0.9/N side by side and
#                      JAX's default for one alone. Two scripts at once on one card, e.g. an evaluation beside a
#                      training, each take a share: CARD_SHARE=0.45 ... side & CARD_SHARE=0.45 ... evaluations (other
#                      OUTDIRs; without MPS=1: two scripts under one MPS daemon are not tried).
set -uo pipefail
# the share, checked and in one spelling (" 5e-1" -> 0.5)
if ! share=$(python3 -c "import sys; x = float(sys.argv[1]); print(x) if 0 < x <= 1 else sys.exit(1)" \
    "${CARD_SHARE:-0.9}" 2>/dev/null); then
  echo "CARD_SHARE=${CARD_SHARE:-}: not a fraction of the card's memory; allowed: a number in (0, 1] (unset: 0.9 side by" \
    "side)" >&2
  exit 2
fi
[ -n "${CARD_SHARE:-}" ] && export XLA_PYTHON_CLIENT_MEM_FRACTION=$share  # every process; side by side ones divide it
share_of() {  # share_of N [DIGITS]: each of N processes side by side gets this fraction of the card's memory
  python3 -c "print(round($share / $1, ${2:-3}))"
}
eval_seed() {  # eval_seed RUN SEED_INDEX LIMIT_S LOG: the seed's deterministic policy on EVAL_EPISODES episodes at once
  # (with $frac set, the process gets that fraction of the card's memory; JAX's own default otherwise)
  timeout -k 10 "$3" ${frac:+env XLA_PYTHON_CLIENT_MEM_FRACTION=$frac} python3 -m experiments.evaluate path="$1" \
    seed_index="$2" episodes="${EVAL_EPISODES:-256}" eval_envs="${EVAL_EPISODES:-256}" seed="${EVAL_SEED:-1000}" \
    max_seconds="${EVAL_MAX_S:-20}" progress=false > "$4" 2>&1
}
report() {  # report SEED_INDEX RC LOG JSONL: the exit status, the summary and JSON lines, the JSON kept in JSONL
  echo "eval seed $1 rc=$2"; grep -v 'it/s\]$' "$3" | tail -2; grep '^{' "$3" >> "$4" || true
}
evaluate_one() {  # evaluate_one DIR GIVEN_STATE LIMIT_S KEY=VALUE...: experiments.evaluate (the evaluate part's
  # defaults, then the given keys) into DIR: evaluate.log, eval_state.npz (paused: exit 75), evaluate.jsonl (ended: exit 0);
  # GIVEN_STATE (a file a call before returned) resumes it, and one that cannot be read plays nothing. A key
  # command=experiments.paper.table or command=experiments.paper.curves runs that command instead (the same keys
  # pause and resume it; its own out= says where it writes)
  local dir=$1 given=$2 limit=$3 rc what module=experiments.evaluate arg; shift 3
  local keys=()
  for arg in "$@"; do
    case $arg in command=*) module=${arg#command=} ;; *) keys+=("$arg") ;; esac
  done
  mkdir -p "$dir"
  case $module in
    experiments.evaluate|experiments.paper.table|experiments.paper.curves) ;;
    *) echo "evaluate: command=$module is not one of experiments.evaluate, experiments.paper.table," \
         "experiments.paper.curves; nothing evaluated" | tee "$dir/evaluate.log"; return 1 ;;
  esac
  if [ -z "$given" ]; then rm -f "$dir/eval_state.npz"  # a fresh evaluation: no leftover of an earlier one
  elif ! cp "$given" "$dir/eval_state.npz"; then  # never start afresh in place of a resume that was asked for
    echo "evaluate: cannot read the state to resume, $given; nothing evaluated" | tee "$dir/evaluate.log"; return 1
  fi
  # shellcheck disable=SC2086  # EVAL_ARGS: key=value words
  python3 -m "$module" episodes="${EVAL_EPISODES:-1000}" eval_envs="${EVAL_EPISODES:-1000}" \
    seed="${EVAL_SEED:-1000}" max_seconds="${EVAL_MAX_S:-1000}" compact="${EVAL_COMPACT:-true}" progress=false \
    ${EVAL_ARGS:-} "${keys[@]}" state="$dir/eval_state.npz" stop_after_seconds="$limit" > "$dir/evaluate.log" 2>&1
  rc=$?
  case $rc in
    0) what="done" ;;
    75) what="paused: resume with EVAL_STATE=<eval_state.npz>" ;;
    *) what="failed; a state given is kept in eval_state.npz" ;;
  esac
  echo "evaluate rc=$rc ($what) $(date -u +%T)" | tee -a "$dir/evaluate.log"
  grep '^{' "$dir/evaluate.log" > "$dir/evaluate.jsonl" || rm -f "$dir/evaluate.jsonl"
}
out=${1:?usage: bench/gpu.sh OUTDIR [part ...]}; shift
out=$(realpath -m "$out")  # absolute: the parts write into it from other folders
parts=${*:-physics env kernel}
mkdir -p "$out"
export XLA_FLAGS=${XLA_FLAGS:---xla_gpu_triton_gemm_any=true} PYTHONUNBUFFERED=1
{ date -u; nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv,noheader
  python3 -c 'import jax, mujoco; print("jax", jax.__version__, "mujoco", mujoco.__version__, jax.devices())'; } \
  2>&1 | tee "$out/card.txt"
# MPS=1: the processes of a call (side by side arms, evaluations) share the card through CUDA MPS (kernels of several
# processes at once, instead of time slices); the daemon is started here and stopped at the end, and a card where a
# client cannot start under it goes on without
if [ "${MPS:-0}" = 1 ]; then
  export CUDA_MPS_PIPE_DIRECTORY=/tmp/mps-pipe CUDA_MPS_LOG_DIRECTORY=/tmp/mps-log
  mkdir -p $CUDA_MPS_PIPE_DIRECTORY $CUDA_MPS_LOG_DIRECTORY
  if nvidia-cuda-mps-control -d && timeout 90 python3 -c 'import jax; jax.numpy.ones(1).block_until_ready()'; then
    echo "MPS on" | tee -a "$out/card.txt"; trap 'echo quit | nvidia-cuda-mps-control' EXIT
  else
    echo quit | nvidia-cuda-mps-control 2>/dev/null; unset CUDA_MPS_PIPE_DIRECTORY CUDA_MPS_LOG_DIRECTORY
    echo "MPS could not start: time slices" | tee -a "$out/card.txt"
  fi
fi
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
               [ "${EVAL_CONCURRENT:-0}" = 1 ] && [ "$seeds" -gt 0 ] && frac=$(share_of "$seeds" 2)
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
    arms)    # the learning ablation (docs/ablations.md): per "name=key=value ..." entry of ARMS (entries split by ';'),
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
    side)    # N arms side by side on the one card: per "name=key=value ..." entry of ARMS (split by ';'), its own
             # process of experiments.train (SIDE_SCENARIO, default l1; the default sym 0.5 unless the arm or its preset says, 2 seeds vmapped, no evaluation inside) with CARD_SHARE/N (0.9/N) of the card's
             # memory, stopped at its total_steps, at SIDE_STEPS policy steps per seed if set (stop_after_steps), or by
             # SIGINT SIDE_S seconds after the part began (one deadline for every arm, however late it started; a
             # checkpoint either way); RESUME=<folder of arm_<name>.tgz> continues each arm from its archive, or from
             # <folder>/<name>/ (an archive unpacked, its <name>.log renamed <name>/train.log, as under results/), with
             # fresh episodes at the saved ages and push phases (the archive keeps the env clock, not the env state),
             # the entry's key=value on top (those experiments.train lets change on resume: e.g. "l1_b=total_steps=
             # 50000000 keep_checkpoints=20" goes on past the budget); an arm with neither is skipped.
             # arm_<name>.tgz (logs, CSVs, the last checkpoint's training state and policy) lands in OUTDIR as soon as
             # that arm stops; then every seed of every arm is evaluated side by side (deterministic, EVAL_EPISODES
             # episodes capped at EVAL_MAX_S, EVAL_SEED) in the time left until CALL_S, their logs and JSON in
             # OUTDIR/evals.tgz; side.txt sums up.
             rm -rf /tmp/side; mkdir -p /tmp/side/eval
             IFS=';' read -ra specs <<< "${ARMS:?ARMS='U1=num_envs=1024;G1=...'}"
             frac=$(share_of ${#specs[@]})
             pids=(); names=(); side_start=$SECONDS
             for spec in "${specs[@]}"; do
               name=${spec%%=*}; args=${spec#*=}; [ "$args" = "$spec" ] && args=""
               run=/tmp/side/$name
               if [ -n "${RESUME:-}" ]; then
                 if [ -f "$RESUME/arm_$name.tgz" ]; then
                   tar xzf "$RESUME/arm_$name.tgz" -C /tmp/side
                 elif [ -f "$RESUME/$name/config.json" ]; then  # an archive as kept under results/: its log in train.log
                   cp -r "$RESUME/$name" /tmp/side/ && { [ ! -f $run/train.log ] || mv $run/train.log $run.log; }
                 else
                   echo "arm $name: neither $RESUME/arm_$name.tgz nor $RESUME/$name/config.json to resume; skipped" \
                     | tee -a "$out/side.txt"; continue
                 fi
                 [ ! -f $run.log ] || mv $run.log $run.log.$(date -u +%Y%m%dT%H%M%S)  # the earlier log kept beside
                 cmd="resume=$run${args:+ $args}"  # the entry's keys on top: those a resume may change (total_steps...)
               else
                 cmd="scenario=${SIDE_SCENARIO:-l1} num_seeds=2 eval_every=0 checkpoint_every=0 run_dir=$run $args"
               fi
               names+=("$name")
               left=$(( ${SIDE_S:-400} - (SECONDS - side_start) )); [ "$left" -lt 30 ] && left=30
               echo "-- arm $name ($cmd) $(date -u +%T), ${left} s, memory share $frac" | tee -a "$out/side.txt"
               ( timeout -s INT -k 90 "$left" env XLA_PYTHON_CLIENT_MEM_FRACTION=$frac python3 -m \
                   experiments.train $cmd ${SIDE_STEPS:+stop_after_steps=$SIDE_STEPS} progress=false > $run.log 2>&1
                 rc=$?
                 # every checkpoint without its env state (hundreds of MB at thousands of envs), the older ones
                 # without their training state too: the newest resumes, each keeps its policy (a learning curve's
                 # points: experiments.evaluate path=<run>/checkpoints/<step>@<i>)
                 steps=$(ls $run/checkpoints 2>/dev/null | grep -E '^[0-9]+$' | sort -n); last=$(tail -1 <<< "$steps")
                 # ppo.checkpoint.ENV_STATE_DROPPED: a resume starts fresh episodes (carrying the step's env_clock)
                 [ -n "$last" ] && touch "$run/checkpoints/$last/env_state.dropped"
                 older=(); for s in $(head -n -1 <<< "$steps"); do older+=(--exclude="$name/checkpoints/$s/train_state" --exclude="$name/checkpoints/$s/env_clock"); done
                 (cd /tmp/side && tar czf "$out/arm_$name.tgz" --exclude='env_state' "${older[@]}" \
                    $(ls -d $name/* 2>/dev/null | grep -v '/checkpoints$') ${last:+"$name/checkpoints"} $name.log*)
                 echo "arm $name rc=$rc at $(date -u +%T): $(grep '^{' $run.log | tail -1 | python3 -c \
                   "import json,sys; r=json.loads(sys.stdin.read() or '{}'); print({k: r.get(k) for k in ('iteration', \
                   'env_steps', 'steps_per_s', 'episode_duration_s', 'compile_s', 'wall_time_s')})")" \
                   | tee -a "$out/side.txt" ) &
               pids+=($!)
               # SIDE_STAGGER=1 (default): the next arm starts once this one has compiled (or stopped): four XLA
               # compiles at once on one card took 240-250 s each against 47 s alone, and two failed in ptxas
               if [ "${SIDE_STAGGER:-1}" = 1 ]; then
                 while kill -0 "$!" 2>/dev/null && ! grep -q '^compiled in' $run.log 2>/dev/null; do sleep 2; done
               fi
             done
             for p in "${pids[@]}"; do wait "$p"; done
             limit=$(( ${CALL_S:-585} - SECONDS - 20 ))
             if [ "${EVAL_EPISODES:-256}" = 0 ] || [ "$limit" -le 30 ]; then
               echo "no evaluation (EVAL_EPISODES=0 or ${limit} s left)" | tee -a "$out/side.txt"
             else
               # one evaluation process per group of arms that share the env and network (their seeds stacked in
               # one program, experiments.evaluate path=a@0,a@1,b@0,...), the groups side by side
               mapfile -t groups < <(python3 - "${names[@]}" <<'PY'
import json, os, sys
from experiments.common.models import ARCH_KEYS  # what a stacked evaluation must share (and the env)
groups = {}
for name in sys.argv[1:]:
    ckpts = [p for p in os.listdir(f"/tmp/side/{name}/checkpoints") if p.isdigit()] if os.path.isdir(
        f"/tmp/side/{name}/checkpoints") else []
    if not ckpts:  # an arm that failed before its first checkpoint: nothing to evaluate
        print(f"arm {name}: no checkpoint, not evaluated", file=sys.stderr)
        continue
    c = json.load(open(f"/tmp/side/{name}/config.json"))
    key = json.dumps([c.get("scenario"), c.get("env")] + [c.get(k) for k in ARCH_KEYS])
    groups.setdefault(key, []).extend(f"/tmp/side/{name}@{i}" for i in range(int(c.get("num_seeds", 1))))
if groups:
    print("\n".join(",".join(g) for g in groups.values()))
PY
)
               [ "${#groups[@]}" -eq 0 ] && { echo "no arm to evaluate" | tee -a "$out/side.txt"; continue; }
               frac=$(share_of ${#groups[@]}); pids=()
               echo "evaluating ${#groups[@]} group(s) side by side, ${limit} s: ${groups[*]}" | tee -a "$out/side.txt"
               for k in "${!groups[@]}"; do
                 eval_seed "${groups[$k]}" 0 "$limit" /tmp/side/eval/group$k.log & pids+=($!)
               done
               for k in "${!groups[@]}"; do
                 wait "${pids[$k]}"; echo "eval group $k rc=$?" >> "$out/side.txt"
                 grep '^{' /tmp/side/eval/group$k.log | sed 's/^/eval /' >> "$out/side.txt"
               done
               (cd /tmp/side && tar czf "$out/evals.tgz" eval)
               grep '^eval ' "$out/side.txt"
             fi ;;
    evaluate) # one long evaluation over several calls: EVAL_PATHS (experiments.evaluate's path=, several stacked),
             # EVAL_SCENARIO (default: the runs'), EVAL_EPISODES (default 1000), EVAL_MAX_S (default 1000, the paper's),
             # EVAL_SEED, EVAL_COMPACT (default true: the tail at a smaller batch), EVAL_ARGS (more key=value);
             # EVAL_STATE=<the state file a call before returned> resumes it.
             # The evaluation pauses 30 s before CALL_S (or after EVAL_PAUSE_S seconds: stop_after_seconds) into
             # OUTDIR/eval_state.npz, which comes back (about 2 kB per episode in play) for the next call;
             # OUTDIR/evaluate.log holds the output, evaluate.jsonl the summaries once it has ended (exit 0; 75: paused)
             left=$(( ${CALL_S:-585} - SECONDS - 30 )); [ "$left" -lt 30 ] && left=30
             if evaluate_one "$out" "${EVAL_STATE:-}" "${EVAL_PAUSE_S:-$left}" \
               path="${EVAL_PATHS:?EVAL_PATHS=<run>@0,<run>@1,...}" ${EVAL_SCENARIO:+scenario=$EVAL_SCENARIO}; then
               tail -3 "$out/evaluate.log"
             fi ;;
    evaluations) # several long evaluations side by side on the one card (one process each, CARD_SHARE/N of its memory;
             # with MPS=1 their kernels run at once): per "name=key=value ..." entry of EVALS (split by ';'; e.g.
             # "l2=path=a@0,a@1 scenario=l2;t1k=path=baseline scenario=t1"), experiments.evaluate with the evaluate
             # part's defaults and knobs (EVAL_EPISODES, EVAL_MAX_S, EVAL_SEED, EVAL_COMPACT, EVAL_ARGS; the entry's
             # keys win), into OUTDIR/<name>/ as that part writes OUTDIR; command=experiments.paper.table (or
             # .curves) in an entry runs that command (e.g. one Table I column each: scenarios=l2 out=...).
             # RESUME=<the OUTDIR a call before returned>: an entry whose <name>/ there holds eval_state.npz resumes
             # from it, one that holds evaluate.jsonl (done) is not played again, the others start afresh. Each
             # pauses 30 s before CALL_S (or after EVAL_PAUSE_S).
             # EVAL_STAGGER=1 (default): the next starts once this one has compiled its first chunk (or stopped), as
             # the side part's arms do. A bad entry (no name, no '=', a name twice): nothing plays, exit 2.
             IFS=';' read -ra specs <<< "${EVALS:?EVALS='name=path=... scenario=...;...'}"
             todo=()
             for spec in "${specs[@]}"; do
               spec=$(echo "$spec" | sed 's/^ *//; s/ *$//'); [ -z "$spec" ] && continue
               name=${spec%%=*}; seen=" ${todo[*]%%=*} "
               if [ "$name" = "$spec" ] || ! [[ "$name" =~ ^[A-Za-z0-9_.-]+$ ]] || [[ "$seen" == *" $name "* ]]; then
                 echo "evaluations: bad entry '$spec'; allowed: name=key=value ... (a name of letters, digits, _ . -," \
                   "once)"
                 exit 2
               fi
               prev=${RESUME:+$RESUME/$name}
               if [ -n "$prev" ] && [ -f "$prev/evaluate.jsonl" ]; then  # ended: its folder comes back again as it was
                 rm -rf "${out:?}/$name"; cp -r "$prev" "$out/$name"; rm -f "$out/$name/eval_state.npz"
                 echo "evaluation $name: done in $RESUME, not played again"; continue
               fi
               todo+=("$spec")
             done
             [ "${#todo[@]}" -gt 0 ] && frac=$(share_of ${#todo[@]})
             names=(); pids=()
             for spec in "${todo[@]}"; do
               name=${spec%%=*}; args=${spec#*=}; prev=${RESUME:+$RESUME/$name}
               given=""; [ -n "$prev" ] && [ -f "$prev/eval_state.npz" ] && given=$prev/eval_state.npz
               left=$(( ${CALL_S:-585} - SECONDS - 30 )); [ "$left" -lt 30 ] && left=30  # from its own start
               echo "-- evaluation $name: $args${given:+ (resumes $given)} $(date -u +%T), memory share $frac"
               # shellcheck disable=SC2086  # the entry's key=value words
               XLA_PYTHON_CLIENT_MEM_FRACTION=$frac evaluate_one "$out/$name" "$given" "${EVAL_PAUSE_S:-$left}" $args &
               pids+=($!); names+=("$name")
               if [ "${EVAL_STAGGER:-1}" = 1 ]; then
                 while kill -0 "$!" 2>/dev/null && ! grep -q '^compiled: ' "$out/$name/evaluate.log" 2>/dev/null; do
                   sleep 2
                 done
               fi
             done
             for p in "${pids[@]}"; do wait "$p"; done
             for name in "${names[@]}"; do
               echo "evaluation $name: $(grep '^evaluate rc=' "$out/$name/evaluate.log")"
             done
             ;;
    *) echo "bench/gpu.sh: unknown part '$part'; allowed: physics env kernel scenes train learn arms side evaluate evaluations" >&2
       exit 2 ;;
  esac
done
