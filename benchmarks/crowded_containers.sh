#!/usr/bin/env bash
# Crowded containers: Sorting n = 6, 8, 10 (UR5, three bins of up to four items each) on the
# evaluation seeds 7400-7409, and Packing n = 6 (Panda, a tray sized to the boxes) on 3000-3009,
# `ours` at 120 s, one run at a time, every solved plan replayed. Tuning seeds: 7250-7252 (the
# ones that took minutes). For the code before the arrangement, run it with KINOTAMP pointing at
# a worktree of that commit. benchmarks/results/crowded-containers/README.md has the findings.
set -euo pipefail
OUT=${1:-benchmarks/results/crowded-containers}
KINOTAMP=${KINOTAMP:-kinotamp}
for n in 6 8 10; do
  $KINOTAMP bench --set generated --seed-start 7400 --instances 10 --domain sorting --n "$n" \
    --methods ours --timeout 120 --jobs 1 --out "$OUT/sorting-n$n"
done
$KINOTAMP bench --set generated --seed-start 3000 --instances 10 --domain packing --n 6 \
  --methods ours --timeout 120 --jobs 1 --out "$OUT/packing-n6"
