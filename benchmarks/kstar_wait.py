"""How long K* (k plans, optimal, lmcut) takes against the length of a satisficing plan, per
generated Blocksworld instance: the evidence for ``topk_wait`` (how long the search waits for K*
before it starts on the satisficing plan) and against a rule on the plan's length, which was
tried and dropped (the length does not tell a K* that ends from one that times out).

For each n and seed it runs the satisficing search (the plan the search would start on) and K*
with ``--k`` plans and ``--timeout`` seconds, one after the other, and prints one row:

    .venv/bin/python benchmarks/kstar_wait.py --n 8 10 12 14 16 20 --seeds 500 501 502

The seeds default to tuning seeds (500-699); the rows are written to stdout as a Markdown table.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

from kinotamp.domains import DOMAINS
from kinotamp.symbolic.topk import plan_satisficing, plan_topk


def row(n: int, seed: int, k: int, timeout: float, tmp: Path) -> str:
    """One instance: greedy plan length and seconds, K*'s status, plans, length and seconds."""
    dom, prob = DOMAINS["blocksworld"].write(n, seed, tmp / f"n{n}-s{seed}")
    t = time.monotonic()
    greedy = plan_satisficing(dom, prob, 30.0)
    tg = time.monotonic() - t
    t = time.monotonic()
    kstar = plan_topk(dom, prob, k=k, timeout=timeout)
    tk = time.monotonic() - t
    glen = len(greedy.plans[0]) if greedy.plans else "-"
    klen = f"{len(kstar.plans[0])}" if kstar.plans else "-"
    cells = (n, seed, glen, f"{tg:.1f}", kstar.status.value, len(kstar.plans), klen, f"{tk:.1f}")
    return "| " + " | ".join(map(str, cells)) + " |"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--n", type=int, nargs="+", default=[8, 10, 12, 14, 16, 20])
    ap.add_argument("--seeds", type=int, nargs="+", default=[500, 501, 502])
    ap.add_argument("--k", type=int, default=30)
    ap.add_argument("--timeout", type=float, default=30.0, help="seconds for K* (default 30)")
    args = ap.parse_args(argv)
    print("| n | seed | greedy plan | greedy s | K* | plans | K* length | K* s |")
    print("|---|---|---|---|---|---|---|---|")
    with tempfile.TemporaryDirectory(prefix="kstar-wait-") as tmp:
        for n in args.n:
            for seed in args.seeds:
                print(row(n, seed, args.k, args.timeout, Path(tmp)), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
