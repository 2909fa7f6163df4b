#!/usr/bin/env bash
# One 10-minute GPU command that does a session's accelerator work, each step time-boxed, results under $OUT:
#   1. `gamma-jax train --config $CONFIG` (default gpu: the first stage of the shipped gamma_gpu weights) until
#      TRAIN_DEADLINE s after the start, into $RUN; export.tar holds the inference export (inference/), and
#      run.tar.part-* the training run. CONFIG=gpu_finetune INIT_FROM=<stage-1 export> is the second stage. EPOCHS,
#      LEARNING_RATE, SEG_ONLY_EPOCHS, STATES, INPUT_FRAME and TRAIN_SET ("--set a.b=c ...") change the preset;
#   2. cloud-to-model latency of CHECKPOINT (the new weights unless set; experiments/bench_latency.py);
#   3. the render benchmark (experiments/bench_render.py), real objects from SAMPLES when present (RENDER_SECONDS=0
#      skips it);
#   4. with MODEL_SECONDS > 0, the network speed table (experiments/bench_model.py, fused and exact FPS);
#   5. with ROLLOUT_SECONDS > 0, native hand rollouts on all cores (bench_rollout.py); with SPLIT_SECONDS > 0, a
#      training split rendered end to end (bench_split_render.py, SPLIT_LIMIT objects x SPLIT_STATES states,
#      SPLIT_WORKERS conversion workers, into $RES/SPLIT_NAME);
#   6. with COMPARE_LIMIT > 0, the shipped weights against the new ones on the first COMPARE_LIMIT validation
#      objects of each generator variety in COMPARE_VARIETIES (experiments/compare_checkpoints.py, polytope caster);
# LATENCY_SECONDS=0 skips step 2, LATENCY_ARGS adds to its arguments. Every record is written under the repo-relative
# RES (experiments/results/device_session) and the run under RUN (out/train/device), so that records name
# repo-relative paths; on exit RES is tarred into $OUT/results.tar, the export into $OUT/export.tar (and, with KEEP_RUN=1,
# the run into run.tar.part-*): the device returns at most 8 files. The shared real objects are linked from
# SAMPLES to ../shared/partnet_mobility_samples, where the CPU machine has them.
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
RES=${RES:-experiments/results/device_session}
RUN=${RUN:-out/train/device}
CHECKPOINT=${CHECKPOINT:-$RUN/inference}  # what latency and the comparison measure; TRAIN_DEADLINE=0 skips training
start=$(date +%s)
mkdir -p "$RES" "$(dirname "$RUN")"
bundle() { tar -cf "$OUT/results.tar" -C "$(dirname "$RES")" "$(basename "$RES")"; }
trap bundle EXIT
quiet() { tr '\r' '\n' | grep -v "step/s\]$\|obj/s\]$\|s/obj\]$\|s/step\]$\|it/s\]$"; }

nvidia-smi --query-gpu=name,memory.total --format=csv,noheader | tee "$RES/device.txt"
sets=(); for pair in "train.epochs=${EPOCHS:-}" "train.learning_rate=${LEARNING_RATE:-}" \
  "train.seg_only_epochs=${SEG_ONLY_EPOCHS:-}" "train.init_from=${INIT_FROM:-}" "data.states=${STATES:-}" \
  "net.input_frame=${INPUT_FRAME:-}"; do [ -n "${pair#*=}" ] && sets+=(--set "$pair"); done
# shellcheck disable=SC2206
sets+=(${TRAIN_SET:-})
if [ "$TRAIN_DEADLINE" -gt 0 ]; then
  timeout $((TRAIN_DEADLINE + 60)) python3 -m gamma_jax.cli train --config "$CONFIG" --out "$RUN" \
    --deadline "$TRAIN_DEADLINE" "${sets[@]}" 2>&1 | quiet | tee "$RES/train_log.txt" | tail -40
  (cd "$RUN" && tar -cf "$OUT/export.tar" inference) && cp "$RUN"/*.json "$RUN"/*.jsonl "$RUN"/*.png "$RES/" 2>/dev/null
  if [ "${KEEP_RUN:-0}" = 1 ]; then tar -cf - --exclude inference -C "$(dirname "$RUN")" "$(basename "$RUN")" | split -b 15M - "$OUT/run.tar.part-"; fi
fi
echo "[$(( $(date +%s) - start )) s] training done"

# latency on both real objects (carry .cache/coacd, or 7236 spends 45 s in CoACD first)
real=(); shared_root=$SAMPLES; if [ -d "$SAMPLES/partnet_mobility_samples/46236" ]; then
  mkdir -p ../shared && ln -sfn "$PWD/$SAMPLES/partnet_mobility_samples" ../shared/partnet_mobility_samples
  real=(--shared ../shared/partnet_mobility_samples); shared_root=../shared; fi
if [ "${LATENCY_SECONDS:-120}" -gt 0 ]; then
  # shellcheck disable=SC2086
  timeout "${LATENCY_SECONDS:-120}" python3 experiments/bench_latency.py --checkpoint "$CHECKPOINT" \
    --out "$RES/latency" --objects 6 --repeats 5 --modes fused exact "${real[@]}" ${LATENCY_ARGS:-} 2>&1 \
    | quiet | tail -12
  echo "[$(( $(date +%s) - start )) s] latency done"; fi
if [ "${RENDER_SECONDS:-90}" -gt 0 ]; then
  timeout "${RENDER_SECONDS:-90}" python3 experiments/bench_render.py --backends polytope mjx --batches 100 --mjx-batch 8 \
    --repeats 2 --out "$RES" --tag gpu --shared "$shared_root" 2>&1 | quiet | tail -20
  echo "[$(( $(date +%s) - start )) s] render benchmark done"; fi
# network speed table (train step B=16 and one-cloud inference, N=10000); saves after each mode, so a cut run keeps fused
if [ "${MODEL_SECONDS:-0}" -gt 0 ]; then
  timeout "$MODEL_SECONDS" python3 experiments/bench_model.py --modes fused exact --no-variants --repeats 5 \
    --out "$RES/bench_model" 2>&1 | quiet | tail -20
  echo "[$(( $(date +%s) - start )) s] network benchmark done"; fi
# native-engine hand rollouts over all the machine's cores (the MJX figure has its own record)
if [ "${ROLLOUT_SECONDS:-0}" -gt 0 ]; then
  timeout "$ROLLOUT_SECONDS" python3 experiments/bench_rollout.py --engines native --seeds 8 18 --native-batches 256 1024 \
    --repeats 3 --tag gpu_machine_native --out "$RES/rollout" 2>&1 | quiet | tail -12
  echo "[$(( $(date +%s) - start )) s] native rollout benchmark done"; fi
# a training split rendered end to end, set-up included (issue 14's >= 1000 clouds/s goal)
if [ "${SPLIT_SECONDS:-0}" -gt 0 ]; then
  # shellcheck disable=SC2086
  timeout "$SPLIT_SECONDS" python3 experiments/bench_split_render.py --limit "${SPLIT_LIMIT:-160}" \
    --states "${SPLIT_STATES:-4}" --workers ${SPLIT_WORKERS:-0 8} --out "$RES/${SPLIT_NAME:-split_render}" 2>&1 \
    | quiet | tail -12
  echo "[$(( $(date +%s) - start )) s] split render benchmark done"; fi
if [ "${COMPARE_LIMIT:-0}" -gt 0 ]; then
  for variety in ${COMPARE_VARIETIES:-0 1}; do
    timeout "${COMPARE_SECONDS:-120}" python3 experiments/compare_checkpoints.py --checkpoints \
      gamma_jax/assets/checkpoints/gamma_gpu "$CHECKPOINT" --limit "$COMPARE_LIMIT" --views 2 \
      --backend polytope --variety "$variety" --out "$RES/compare_v$variety" 2>&1 | quiet | tail -8
    echo "[$(( $(date +%s) - start )) s] validation comparison (variety $variety) done"; done; fi
ls -la "$OUT" "$RES"
