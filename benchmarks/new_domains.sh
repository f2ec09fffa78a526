#!/usr/bin/env bash
# The two domains of issue 13 on held-out evaluation seeds (3000-3009; tuned on seeds 0-9):
# packing n=4 (Panda, walled tray) and sorting n=6 (UR5, three bins), ours vs ours-bfs vs
# sequencing-first at 600 s, one run at a time, every solved plan replayed. One table, both
# domains side by side: benchmarks/results/packing-sorting-eval/table.md.
set -euo pipefail
OUT=${1:-benchmarks/results/packing-sorting-eval}
KINOTAMP=${KINOTAMP:-kinotamp}
for spec in "packing 4" "sorting 6"; do
  set -- $spec
  $KINOTAMP bench --set generated --seed-start 3000 --instances 10 --domain "$1" --n "$2" \
    --methods ours,ours-bfs,sequencing-first --timeout 600 --jobs 1 --out "$OUT"
done
