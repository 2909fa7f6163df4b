#!/usr/bin/env bash
# One GPU-machine command for Table II: `gamma-jax eval manipulation` for both test splits x the four variants, in
# parallel (JOBS processes, each pinned by taskset to its own cores; the network runs on the GPU, the native engine
# on the process's cores), each starting no new object after DEADLINE s; then `gamma-jax eval table2` and the
# machine-wide throughput (experiments/manip_throughput.py: every process's trials over the run's wall time).
# RENDER picks the render preset (cpu: the native caster on the process's cores, as the CPU records; gpu: the
# polytope caster on the GPU); INFER the clustering preset (default: the host's HDBSCAN split, as the CPU records; gpu:
# each object's batch of clouds clustered in one device call, the DBSCAN-made split); OBJECT_BATCH objects a process
# executed together, their refits batched (default 1); MANIP the benchmark preset (cpu, as the CPU records; gpu: the
# same trials and refit, each object's proposals in one device program, normals included, session 19); ENGINE the
# rollout engine (native: mujoco.rollout on the process's cores; mjx: the GPU, in chunks of ManipBenchConfig.mjx_chunk
# control steps); VARIANTS and SPLITS narrow the run.
# WARMUP=1 (default) first runs one process alone (unseen instances, full, OBJECT_BATCH objects, the same trials) to
# fill the persistent compilation cache ($GAMMA_JAX_CACHE/jax), so that the parallel processes load their programs
# instead of compiling the same ones at once on 16/JOBS cores each: on one H100 (2026-12-24) eight processes started
# cold finished no object in 200 s. Its record goes to $RESULTS/warmup/ (in the tar, not counted); its seconds are
# printed.
# The records land under the repo-relative RESULTS (experiments/results/manipulation_gpu), so that they name
# repo-relative paths, and are tarred into $OUT/results.tar on exit (the device returns at most 8 files).
# Usage on the device: OUT=... GAMMA_JAX_COMMIT=<sha> LIMIT=20 TRIALS=5 DEADLINE=420 bash experiments/gpu_manipulation.sh
set -uo pipefail
: "${OUT:?set OUT}"
export PYTHONUNBUFFERED=1 XLA_PYTHON_CLIENT_PREALLOCATE=false
RESULTS=${RESULTS:-experiments/results/manipulation_gpu}
mkdir -p "$RESULTS"
trap 'tar -cf "$OUT/results.tar" -C "$(dirname "$RESULTS")" "$(basename "$RESULTS")"' EXIT
CORES=$(nproc)
JOBS=${JOBS:-8}
PER=$(( CORES / JOBS ))
if [ "${WARMUP:-1}" = 1 ]; then
  mkdir -p "$RESULTS/warmup"
  w0=$(date +%s)
  python3 -m gamma_jax.cli eval manipulation --split unseen-instances --variant full --limit "${OBJECT_BATCH:-1}" \
    --trials "${TRIALS:-5}" --render "${RENDER:-cpu}" --infer "${INFER:-default}" --object-batch "${OBJECT_BATCH:-1}" \
    --config "${MANIP:-cpu}" --engine "${ENGINE:-native}" --out "$RESULTS/warmup/warmup.json" > "$RESULTS/warmup/warmup.log" 2>&1
  rc=$?
  echo "[$(( $(date +%s) - w0 )) s] warm-up (compiles, one process on all cores) rc $rc"
fi
start=$(date +%s)
k=0
for split in ${SPLITS:-unseen-instances unseen-categories}; do
  for variant in ${VARIANTS:-full no-affordance no-adaptation oracle}; do
    cores="$(( k * PER ))-$(( k * PER + PER - 1 ))"
    name="manip_${split//-/_}_$variant"
    taskset -c "$cores" python3 -m gamma_jax.cli eval manipulation --split "$split" --variant "$variant" \
      --limit "${LIMIT:-20}" --trials "${TRIALS:-5}" --render "${RENDER:-cpu}" --infer "${INFER:-default}" --object-batch "${OBJECT_BATCH:-1}" --config "${MANIP:-cpu}" --engine "${ENGINE:-native}" --deadline "${DEADLINE:-420}" --out "$RESULTS/$name.json" \
      > "$RESULTS/$name.log" 2>&1 &
    k=$(( k + 1 ))
  done
done
wait
wall=$(( $(date +%s) - start ))
echo "[$wall s] manipulation records done"
python3 -m gamma_jax.cli eval table2 --results "$RESULTS" 2>&1 | tail -3
python3 experiments/manip_throughput.py --results "$RESULTS" --wall "$wall" --processes "$k" --cores "$CORES" 2>&1 | tail -8
tail -n 3 "$RESULTS"/*.log | tr '\r' '\n' | grep -v "it/s\]$\|s/it\]$\|obj/s\]$\|s/obj\]$" | tail -40
