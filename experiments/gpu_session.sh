#!/usr/bin/env bash
# One 10-minute GPU command that does a session's accelerator work, each step time-boxed, results under $OUT:
#   1. `gamma-jax train --config $CONFIG` (default gpu: the first stage of the shipped gamma_gpu weights) until
#      TRAIN_DEADLINE s after the start, into /tmp/run; export.tar holds the inference export (inference/), and
#      run.tar.part-* the training run. CONFIG=gpu_finetune INIT_FROM=<stage-1 export> is the second stage. EPOCHS,
#      LEARNING_RATE, SEG_ONLY_EPOCHS, STATES, INPUT_FRAME and TRAIN_SET ("--set a.b=c ...") change the preset;
#   2. cloud-to-model latency with the new weights (experiments/bench_latency.py);
#   3. the render benchmark (experiments/bench_render.py), real objects from SAMPLES when present (RENDER_SECONDS=0
#      skips it);
#   4. with MODEL_SECONDS > 0, the network speed table (experiments/bench_model.py, fused and exact FPS);
#   5. with COMPARE_LIMIT > 0, the shipped weights against the new ones on the first COMPARE_LIMIT validation
#      objects of each generator variety in COMPARE_VARIETIES (experiments/compare_checkpoints.py, polytope caster);
# LATENCY_SECONDS=0 skips step 2, LATENCY_ARGS adds to its arguments. Everything but export.tar (and, with
# KEEP_RUN=1, run.tar.part-*) is tarred into results.tar on exit: the device returns at most 8 files.
# Usage on the device: OUT=... GAMMA_JAX_COMMIT=<sha> bash experiments/gpu_session.sh
# Budget (H100, 2026-12-13): rendering the 328 training objects x 40 views takes ~100-180 s of TRAIN_DEADLINE, the
# first epoch ~80 s (compile), later epochs of 13120 clouds ~18 s; latency needs ~120 s (two FPS modes compile), the
# render benchmark ~60 s. Keep TRAIN_DEADLINE + 60 + LATENCY_SECONDS + RENDER_SECONDS + MODEL_SECONDS under 600 s.
set -uo pipefail
: "${OUT:?set OUT}"
TRAIN_DEADLINE=${TRAIN_DEADLINE:-330}
CONFIG=${CONFIG:-gpu}
SAMPLES=${SAMPLES:-.samples}  # holds partnet_mobility_samples/ (../shared does not travel to the device)
export PYTHONUNBUFFERED=1
start=$(date +%s)
mkdir -p "$OUT/results"
bundle() { (cd "$OUT" && tar -cf results.tar results && rm -rf results); }
trap bundle EXIT
quiet() { tr '\r' '\n' | grep -v "step/s\]$\|obj/s\]$\|s/obj\]$\|s/step\]$\|it/s\]$"; }

nvidia-smi --query-gpu=name,memory.total --format=csv,noheader | tee "$OUT/results/device.txt"
sets=(); for pair in "train.epochs=${EPOCHS:-}" "train.learning_rate=${LEARNING_RATE:-}" \
  "train.seg_only_epochs=${SEG_ONLY_EPOCHS:-}" "train.init_from=${INIT_FROM:-}" "data.states=${STATES:-}" \
  "net.input_frame=${INPUT_FRAME:-}"; do [ -n "${pair#*=}" ] && sets+=(--set "$pair"); done
# shellcheck disable=SC2206
sets+=(${TRAIN_SET:-})
timeout $((TRAIN_DEADLINE + 60)) python3 -m gamma_jax.cli train --config "$CONFIG" --out /tmp/run \
  --deadline "$TRAIN_DEADLINE" "${sets[@]}" 2>&1 | quiet | tee "$OUT/results/train_log.txt" | tail -40
(cd /tmp/run && tar -cf "$OUT/export.tar" inference) && cp /tmp/run/*.json /tmp/run/*.jsonl /tmp/run/*.png "$OUT/results/" 2>/dev/null
if [ "${KEEP_RUN:-0}" = 1 ]; then (cd /tmp && tar -cf - --exclude run/inference run | split -b 15M - "$OUT/run.tar.part-"); fi
echo "[$(( $(date +%s) - start )) s] training done"

# latency on the real cabinet 46236 too (7236 would spend 45 s in CoACD first)
real=(); if [ -d "$SAMPLES/partnet_mobility_samples/46236" ]; then
  mkdir -p /tmp/real && ln -sfn "$PWD/$SAMPLES/partnet_mobility_samples/46236" /tmp/real/46236 && real=(--shared /tmp/real); fi
if [ "${LATENCY_SECONDS:-120}" -gt 0 ]; then
  # shellcheck disable=SC2086
  timeout "${LATENCY_SECONDS:-120}" python3 experiments/bench_latency.py --checkpoint /tmp/run/inference \
    --out "$OUT/results/latency" --objects 6 --repeats 5 --modes fused exact "${real[@]}" ${LATENCY_ARGS:-} 2>&1 \
    | quiet | tail -12
  echo "[$(( $(date +%s) - start )) s] latency done"; fi
if [ "${RENDER_SECONDS:-90}" -gt 0 ]; then
  timeout "${RENDER_SECONDS:-90}" python3 experiments/bench_render.py --backends polytope mjx --batches 100 --mjx-batch 8 \
    --repeats 2 --out "$OUT/results" --tag gpu --shared "$SAMPLES" 2>&1 | quiet | tail -20
  echo "[$(( $(date +%s) - start )) s] render benchmark done"; fi
# network speed table (train step B=16 and one-cloud inference, N=10000); saves after each mode, so a cut run keeps fused
if [ "${MODEL_SECONDS:-0}" -gt 0 ]; then
  timeout "$MODEL_SECONDS" python3 experiments/bench_model.py --modes fused exact --no-variants --repeats 5 \
    --out "$OUT/results/bench_model" 2>&1 | quiet | tail -20
  echo "[$(( $(date +%s) - start )) s] network benchmark done"; fi
if [ "${COMPARE_LIMIT:-0}" -gt 0 ]; then
  for variety in ${COMPARE_VARIETIES:-0 1}; do
    timeout "${COMPARE_SECONDS:-120}" python3 experiments/compare_checkpoints.py --checkpoints \
      gamma_jax/assets/checkpoints/gamma_gpu /tmp/run/inference --limit "$COMPARE_LIMIT" --views 2 \
      --backend polytope --variety "$variety" --out "$OUT/results/compare_v$variety" 2>&1 | quiet | tail -8
    echo "[$(( $(date +%s) - start )) s] validation comparison (variety $variety) done"; done; fi
ls -la "$OUT" "$OUT/results"
