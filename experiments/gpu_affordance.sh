#!/usr/bin/env bash
# One GPU-machine command for the affordance stage, each step time-boxed, results under $OUT:
#   1. grasp labels on the first TRAIN_OBJECTS training and VAL_OBJECTS validation objects (render -> shipped network
#      -> proposals -> native trials), `gamma-jax data grasp --shard K/SHARDS`: SHARDS processes, each pinned by
#      taskset to its own cores, write one folder; meanwhile the rollout benchmark (experiments/bench_rollout.py, MJX on
#      the GPU vs native mujoco.rollout) runs pinned to the last core(s) when BENCH_SECONDS > 0;
#   2. the scorer trained on them, `gamma-jax train-grasp --config gpu` -> $OUT/affordance.tar (checkpoint + labels);
#   3. `gamma-jax eval grasp` with the new scorer on both test splits (EVAL_OBJECTS each) and on the real objects in
#      $SAMPLES/partnet_mobility_samples when present, in parallel -> $OUT/grasp_*.json/.md.
# Usage on the device: OUT=... GAMMA_JAX_COMMIT=<sha> bash experiments/gpu_affordance.sh
set -uo pipefail
: "${OUT:?set OUT}"
# the device brings back at most 8 files from $OUT: everything also goes into one tarball at exit
trap '(cd "$OUT" && tar cf /tmp/affordance_results.tar --exclude affordance.tar . && mv /tmp/affordance_results.tar "$OUT/results.tar")' EXIT
export PYTHONUNBUFFERED=1 XLA_PYTHON_CLIENT_PREALLOCATE=false
G="python3 -m gamma_jax.cli"
SHARDS=${SHARDS:-3}
CORES=$(nproc)
PER=$(( (CORES - 1) / SHARDS ))
SAMPLES=${SAMPLES:-.samples}
quiet() { tr '\r' '\n' | grep -v "obj/s\]$\|it/s\]$\|s/obj\]$\|s/it\]$"; }
start=$(date +%s)
stamp() { echo "[$(( $(date +%s) - start )) s] $1"; }
cores() { echo "$(( $1 * PER ))-$(( $1 * PER + PER - 1 ))"; }
LABELS="--set grasp.states=2 --set grasp.views=2 --set grasp.proposals_per_part=${PROPOSALS:-32}"

if [ "${BENCH_SECONDS:-0}" -gt 0 ]; then
  (timeout "$BENCH_SECONDS" taskset -c "$((CORES - 1))" python3 experiments/bench_rollout.py --engines mjx \
     --mjx-batches ${MJX_BATCHES:-1024 4096 16384} --seeds 8 --repeats 3 --out "$OUT" --tag gpu_mjx 2>&1 | quiet \
     > "$OUT/bench_rollout_mjx.log") &
  bench=$!
fi
label() {  # split limit seconds
  for k in $(seq 0 $((SHARDS - 1))); do
    timeout "$3" taskset -c "$(cores "$k")" $G data grasp --split "$1" --limit "$2" --shard "$k/$SHARDS" $LABELS \
      --out "/tmp/labels/$1" > "$OUT/labels_$1_$k.log" 2>&1 &
  done
  wait $(jobs -p | grep -v "^${bench:-none}$")
  ls /tmp/labels/"$1"/labels_*.npz | wc -l
}
label train "${TRAIN_OBJECTS:-96}" "${LABEL_SECONDS:-230}"; stamp "train labels"
# each process spends ~40 s loading and compiling before its first object: give validation at least 120 s
label validation "${VAL_OBJECTS:-16}" "${VAL_SECONDS:-150}"; stamp "validation labels"
$G train-grasp --config gpu --labels /tmp/labels/train --val-labels /tmp/labels/validation --out /tmp/affordance_gpu \
  2>&1 | tail -3; stamp "scorer"
rm -rf /tmp/labels/*/mjcf; (cd /tmp && tar cf "$OUT/affordance.tar" affordance_gpu labels)

evals=()
for split in unseen-instances unseen-categories; do
  k=${#evals[@]}
  timeout "${EVAL_SECONDS:-150}" taskset -c "$(cores "$k")" $G eval grasp --split "$split" \
    --limit "${EVAL_OBJECTS:-8}" --scorer /tmp/affordance_gpu --out "$OUT/grasp_${split//-/_}.json" \
    > "$OUT/eval_$split.log" 2>&1 & evals+=($!)
done
if [ -d "$SAMPLES/partnet_mobility_samples/46236" ]; then
  timeout "${EVAL_SECONDS:-150}" taskset -c "$(cores 2)" $G eval grasp --objects "$SAMPLES"/partnet_mobility_samples/* \
    --scorer /tmp/affordance_gpu --out "$OUT/grasp_real_partnet.json" > "$OUT/eval_real.log" 2>&1 & evals+=($!)
fi
wait "${evals[@]}"; stamp "grasp benchmarks"
[ -n "${bench:-}" ] && { wait "$bench"; tail -12 "$OUT/bench_rollout_mjx.log"; }
for f in "$OUT"/grasp_*.md; do echo "== $f"; cat "$f"; done
ls -la "$OUT"
