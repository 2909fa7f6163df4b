#!/usr/bin/env bash
# One GPU-machine command for the affordance stage, each step time-boxed, results under $OUT:
#   1. grasp labels on TRAIN_OBJECTS training objects and VAL_OBJECTS validation objects (render -> shipped network ->
#      proposals -> native trials on all cores), `gamma-jax data grasp`;
#   2. the scorer trained on them, `gamma-jax train-grasp --config gpu` -> $OUT/affordance.tar (checkpoint + labels);
#   3. the rollout benchmark (experiments/bench_rollout.py: native mujoco.rollout on all cores vs MJX on the GPU);
#   4. with COMPARE (checkpoint folders), experiments/compare_checkpoints.py on 96 validation objects.
# Usage on the device: OUT=... GAMMA_JAX_COMMIT=<sha> bash experiments/gpu_affordance.sh
set -uo pipefail
: "${OUT:?set OUT}"
export PYTHONUNBUFFERED=1
G="python3 -m gamma_jax.cli"
quiet() { tr '\r' '\n' | grep -v "obj/s\]$\|it/s\]$\|s/obj\]$\|s/it\]$"; }
start=$(date +%s)
stamp() { echo "[$(( $(date +%s) - start )) s] $1"; }
LABELS="--set grasp.states=2 --set grasp.views=2 --set grasp.proposals_per_part=${PROPOSALS:-32}"
timeout "${LABEL_SECONDS:-220}" $G data grasp --split train --limit "${TRAIN_OBJECTS:-64}" $LABELS \
  --out /tmp/labels/train 2>&1 | quiet | tail -4; stamp "train labels"
timeout "${VAL_SECONDS:-50}" $G data grasp --split validation --limit "${VAL_OBJECTS:-12}" $LABELS \
  --out /tmp/labels/validation 2>&1 | quiet | tail -4; stamp "validation labels"
$G train-grasp --config gpu --labels /tmp/labels/train --val-labels /tmp/labels/validation --out /tmp/affordance_gpu \
  2>&1 | tail -3; stamp "scorer"
rm -rf /tmp/labels/*/mjcf; (cd /tmp && tar cf "$OUT/affordance.tar" affordance_gpu labels)
timeout "${BENCH_SECONDS:-130}" python3 experiments/bench_rollout.py --native-batches 64 256 1024 \
  --mjx-batches 256 1024 4096 --repeats 3 --out "$OUT" --tag gpu 2>&1 | quiet | tail -14; stamp "rollout benchmark"
if [ -n "${COMPARE:-}" ]; then
  timeout "${COMPARE_SECONDS:-130}" python3 experiments/compare_checkpoints.py --checkpoints $COMPARE --limit 96 \
    --views 2 --backend polytope --out "$OUT/compare" 2>&1 | quiet | tail -8; stamp "checkpoint comparison"; fi
ls -la "$OUT"
