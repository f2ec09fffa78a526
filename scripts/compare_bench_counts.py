"""Compare the per-trial counts of two ``kinotamp bench`` results files (behaviour unchanged?).

    python scripts/compare_bench_counts.py BEFORE.csv AFTER.csv

Prints every trial (domain, instance, method) whose success, status, node, refinement, retry,
backtrack or action count, or replay verdict differs, and the number of such trials; exits 1 when
there are any. Planning times are summed for reference only (they depend on the machine's load).
"""

from __future__ import annotations

import csv
import sys

KEYS = ("success", "status", "nodes", "refinements", "retries", "backtracks", "actions", "replay_ok")


def read(path: str) -> dict[tuple[str, str, str], dict[str, str]]:
    """The rows of a results.csv by (domain, instance, method)."""
    with open(path, newline="") as f:
        return {(r["domain"], r["instance"], r["method"]): r for r in csv.DictReader(f)}


def main(argv: list[str]) -> int:
    """Compare ``argv[0]`` with ``argv[1]``; 0 when no trial differs."""
    a, b = read(argv[0]), read(argv[1])
    print(f"{len(a)} trials in {argv[0]}, {len(b)} in {argv[1]}")
    diff = 0
    for k in sorted(set(a) | set(b)):
        if k not in a or k not in b:
            print(f"only in one file: {k}")
            diff += 1
            continue
        d = {c: (a[k][c], b[k][c]) for c in KEYS if a[k][c] != b[k][c]}
        if d:
            diff += 1
            print(k, d)
    print(f"{diff} trials differ in {', '.join(KEYS)}")
    for path, rows in ((argv[0], a), (argv[1], b)):
        total = sum(float(r["planning_time_s"]) for r in rows.values())
        print(f"sum of planning times in {path}: {total:.1f} s")
    return 1 if diff else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
