"""How different the plans of the state graph are: K*'s top-k against replanned alternatives.

For each Blocksworld instance it runs K* (k plans) and counts the distinct *action sets* among
its plans (two plans that make the same moves in another order count once), then asks the
replanner (``kinotamp.symbolic.replan``) for alternatives from the initial state: the i-th
forbids, everywhere, the i-th "temporary" move of K*'s first plan (an action none of whose
effects is a goal atom: a block put down on the table or on a block that is not its goal place),
the kind of move that geometry refuses on a crowded table. It prints one row per instance:
K* plans, their distinct action sets, and how many of the alternatives were found and are new
action sets.

    .venv/bin/python benchmarks/plan_diversity.py --n 8 10 12 --seeds 0 1 2 3 4
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

from kinotamp.domains import DOMAINS
from kinotamp.symbolic.pddl import load_task
from kinotamp.symbolic.replan import ReplanQuery, replan
from kinotamp.symbolic.topk import plan_topk


def temporary_moves(task, plan) -> list[str]:
    state, out = task.init, []
    for a in plan:
        act = task.action(a)
        if not (act.add & task.goal_pos) and act.schema in ("putdown", "stack"):
            out.append(a)
        state = act.apply(state)
    return out


def row(n: int, seed: int, k: int, alternatives: int, timeout: float) -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        dom, prob = DOMAINS["blocksworld"].write(n, seed, Path(tmp))
        task = load_task(dom, prob)
        top = plan_topk(dom, prob, k=k, timeout=timeout)
        sets = {frozenset(p) for p in top.plans}
        found = new = 0
        if top.plans:
            for a in temporary_moves(task, top.plans[0])[:alternatives]:
                r = replan(task, ReplanQuery(task.init, never=frozenset({a})), 30)
                if r.plans:
                    found += 1
                    s = frozenset(r.plans[0])
                    new += s not in sets
                    sets.add(s)
    kstar_sets = len({frozenset(p) for p in top.plans})
    return {
        "n": n,
        "seed": seed,
        "kstar_plans": len(top.plans),
        "kstar_sets": kstar_sets,
        "kstar_s": round(top.seconds, 2),
        "alternatives": found,
        "new_sets": new,
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--n", type=int, nargs="+", default=[8, 10, 12])
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2, 3, 4])
    ap.add_argument("-k", type=int, default=30)
    ap.add_argument("--alternatives", type=int, default=5)
    ap.add_argument("--timeout", type=float, default=60.0, help="K*'s budget per instance, s")
    args = ap.parse_args(argv)
    print("| n | seed | K* plans | distinct action sets | K* s | alternatives found | new action sets |")
    print("|---|---|---|---|---|---|---|")
    for n in args.n:
        for seed in args.seeds:
            r = row(n, seed, args.k, args.alternatives, args.timeout)
            print(
                f"| {r['n']} | {r['seed']} | {r['kstar_plans']} | {r['kstar_sets']} | {r['kstar_s']} | "
                f"{r['alternatives']} | {r['new_sets']} |",
                flush=True,
            )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
