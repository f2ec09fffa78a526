"""How many different strategies a finished search's state graph held, per run of a benchmark.

For each run folder of ``kinotamp bench --out DIR`` (``DIR/runs/<domain>/<instance>/<method>/``)
it reads ``graph.json`` and ``stats.json`` and counts the graph's distinct *action sets*: two
plans that make the same moves in another order count once. The plans counted are the ones the
symbolic layer gave from the initial state (K*'s top-k, or the satisficing plan) and, for every
extension by replanning, the shortest way through the graph from the initial state to the state
it was asked from followed by the new plan. It prints one row per run and, per method, how many
runs were solved and the median of distinct action sets:

    .venv/bin/python benchmarks/graph_diversity.py benchmarks/results/replan-ablation/bw10-500
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
from collections import deque
from pathlib import Path


def shortest_paths(graph: dict) -> dict[int, list[str]]:
    """The fewest actions from the initial state to every state of ``graph``."""
    out_edges: dict[int, list[tuple[int, str]]] = {}
    for e in graph["edges"]:
        out_edges.setdefault(e["source"], []).append((e["target"], e["action"]))
    init = graph.get("init", 0)
    paths = {init: []}
    todo = deque([init])
    while todo:
        s = todo.popleft()
        for t, a in out_edges.get(s, ()):
            if t not in paths:
                paths[t] = [*paths[s], a]
                todo.append(t)
    return paths


def action_sets(graph: dict) -> set[frozenset[str]]:
    """The distinct action sets of the graph's plans (see the module's docstring)."""
    sets = {frozenset(p) for p in graph["plans"]}
    paths = shortest_paths(graph)
    for ext in graph.get("extensions", ()):
        src = ext.get("source", 0)
        if src in paths and ext.get("plan"):
            sets.add(frozenset([*paths[src], *ext["plan"]]))
    return sets


def rows(root: Path) -> list[dict]:
    out = []
    for g in sorted(root.glob("runs/*/*/*/graph.json")):
        run = g.parent
        graph = json.loads(g.read_text(encoding="utf-8"))
        stats = json.loads((run / "stats.json").read_text(encoding="utf-8"))
        replay = run / "replay.json"
        replay_ok = json.loads(replay.read_text(encoding="utf-8")).get("ok") if replay.exists() else None
        out.append(
            {
                "instance": run.parent.name,
                "method": run.name,
                "status": stats.get("status", "?"),
                "replay_ok": replay_ok,
                "plans": len(graph["plans"]),
                "extensions": len(graph.get("extensions", ())),
                "action_sets": len(action_sets(graph)),
                "backtracks": stats.get("backtracks", 0),
                "seconds": round(float(stats.get("wall_s", 0.0)), 1),
            }
        )
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("dirs", nargs="+", type=Path, help="output folders of kinotamp bench")
    args = ap.parse_args()
    found = [r for d in args.dirs for r in rows(d)]
    if not found:
        print(f"no run folders with a graph.json under {', '.join(map(str, args.dirs))}", file=sys.stderr)
        return 3
    cols = (
        "instance",
        "method",
        "status",
        "replay_ok",
        "plans",
        "extensions",
        "action_sets",
        "backtracks",
        "seconds",
    )
    print("| " + " | ".join(cols) + " |")
    print("|" + "---|" * len(cols))
    for r in found:
        print("| " + " | ".join(str(r[c]) for c in cols) + " |")
    print()
    print("| method | solved | median distinct action sets | median backtracks |")
    print("|---|---|---|---|")
    for m in sorted({r["method"] for r in found}):
        mine = [r for r in found if r["method"] == m]
        solved = sum(r["status"] == "solved" and r["replay_ok"] is not False for r in mine)
        sets = statistics.median(r["action_sets"] for r in mine)
        backs = statistics.median(r["backtracks"] for r in mine)
        print(f"| {m} | {solved}/{len(mine)} | {sets:g} | {backs:g} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
