#!/usr/bin/env bash
# Labelled-cloud PNGs of a generated object of every category and of the two shared real PartNet-Mobility objects:
# the door/drawer points coloured (revolute red, prismatic blue, static grey) with the true axes drawn.
#   bash experiments/render_gallery.sh [OUT_DIR]     (default experiments/results/gallery; CPU, about a minute)
set -euo pipefail
cd "$(dirname "$0")/.."
out="${1:-experiments/results/gallery}"
bin=.venv/bin/gamma-jax
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
mkdir -p "$out"
for category in cabinet door microwave refrigerator safe washing_machine table; do
  "$bin" objects generate --category "$category" --count 1 --seed 7 --out "$work/objects" > /dev/null
  "$bin" render "$work/objects/${category}_0000" --states 2 --views 1 --seed 0 --config gpu --set render.backend=native \
    --out "$work/$category.npz" --png 2 > /dev/null
  for png in "$work/$category"*.png; do cp "$png" "$out/"; done
done
shared=../shared/partnet_mobility_samples
for id in 7236 46236; do
  if [ -d "$shared/$id" ]; then
    "$bin" render "$shared/$id" --states 2 --views 1 --seed 0 --config gpu --set render.backend=native \
      --out "$work/partnet_$id.npz" --png 2 > /dev/null
    for png in "$work/partnet_$id"*.png; do cp "$png" "$out/"; done
  fi
done
ls "$out"
