"""Planning time against problem size, with the share of each stage and the fitted growth.

Reads one or more ``results.csv`` files of ``kinotamp bench`` (rows are kept per domain, method
and n; a row repeated in a later file replaces the earlier one), and for each n of one domain and
method gives: runs, solved, the median planning time of the solved runs, and where the time of
the solved runs went (symbolic; sampling and IK; collision checking, motion planning and timing;
simulation; the rest). It fits ``t = c * n**p`` to the medians (least squares in log-log) and
prints the exponent ``p``; ``--out`` writes ``scale.png`` and ``scale.md`` there.

    .venv/bin/python benchmarks/scale_plot.py benchmarks/results/paper-600s/results.csv \
        benchmarks/results/beyond-blocksworld-eval/results.csv benchmarks/results/scale-eval/results.csv \
        --domain blocksworld --method ours --out benchmarks/results/scale-eval
"""

from __future__ import annotations

import argparse
import csv
import math
import statistics
import sys
from pathlib import Path

STAGES = {
    "symbolic": ("t_symbolic_s",),
    "sampling and IK": ("t_sampling_s", "t_ik_s"),
    "motion planning": ("t_collision_s", "t_motion_planning_s", "t_timing_s"),
    "simulation": ("t_simulation_s",),
}


def _f(row: dict, key: str) -> float:
    try:
        return float(row.get(key) or 0.0)
    except ValueError:
        return 0.0


def load(paths: list[Path], domain: str, method: str) -> dict[int, list[dict]]:
    rows: dict[tuple[int, str], dict] = {}
    for path in paths:
        with path.open(newline="", encoding="utf-8") as fh:
            for row in csv.DictReader(fh):
                if row["domain"] == domain and row["method"] == method:
                    rows[(int(row["n"]), row["instance"])] = row
    by_n: dict[int, list[dict]] = {}
    for (n, _), row in sorted(rows.items()):
        by_n.setdefault(n, []).append(row)
    return by_n


def summarise(by_n: dict[int, list[dict]]) -> list[dict]:
    out = []
    for n, rows in sorted(by_n.items()):
        ok = [r for r in rows if r["success"] == "True" and r.get("replay_ok", "True") != "False"]
        times = [_f(r, "planning_time_s") for r in ok]
        total = sum(times) or 1.0
        shares = {k: sum(_f(r, c) for r in ok for c in cols) / total for k, cols in STAGES.items()}
        shares["other"] = max(0.0, 1.0 - sum(shares.values()))
        out.append(
            {
                "n": n,
                "runs": len(rows),
                "solved": len(ok),
                "median_s": statistics.median(times) if times else math.nan,
                "shares": shares,
            }
        )
    return out


def fit(summary: list[dict]) -> tuple[float, float]:
    """(c, p) of t = c n^p over the n with a median."""
    pts = [(math.log(s["n"]), math.log(s["median_s"])) for s in summary if s["median_s"] > 0]
    if len(pts) < 2:
        return math.nan, math.nan
    mx = statistics.fmean(x for x, _ in pts)
    my = statistics.fmean(y for _, y in pts)
    p = sum((x - mx) * (y - my) for x, y in pts) / sum((x - mx) ** 2 for x, _ in pts)
    return math.exp(my - p * mx), p


def table(summary: list[dict], c: float, p: float) -> str:
    head = "| n | solved | median s | " + " | ".join(list(STAGES) + ["other"]) + " |"
    lines = [head, "|" + "---|" * (4 + len(STAGES))]
    for s in summary:
        shares = " | ".join(f"{100 * v:.0f} %" for v in s["shares"].values())
        lines.append(f"| {s['n']} | {s['solved']}/{s['runs']} | {s['median_s']:.1f} | {shares} |")
    lines.append("")
    lines.append(f"fit over the medians: t = {c:.3g} * n^{p:.2f}")
    return "\n".join(lines) + "\n"


def plot(summary: list[dict], c: float, p: float, path: Path, title: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ns = [s["n"] for s in summary]
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(7, 7), sharex=True, height_ratios=(3, 2))
    top.plot(ns, [s["median_s"] for s in summary], "o-", label="median planning time (solved runs)")
    if math.isfinite(p):
        xs = [min(ns) + i * (max(ns) - min(ns)) / 50 for i in range(51)]
        top.plot(xs, [c * x**p for x in xs], "--", label=f"fit  t = {c:.2g} n^{p:.2f}")
    for s in summary:
        top.annotate(
            f"{s['solved']}/{s['runs']}",
            (s["n"], s["median_s"]),
            textcoords="offset points",
            xytext=(0, 6),
            ha="center",
            fontsize=8,
        )
    top.set_yscale("log")
    top.set_ylabel("seconds")
    top.set_title(title)
    top.legend(fontsize=8)
    bottom_acc = [0.0] * len(ns)
    for k in [*STAGES, "other"]:
        vals = [100 * s["shares"][k] for s in summary]
        bottom.bar(ns, vals, bottom=bottom_acc, label=k)
        bottom_acc = [a + b for a, b in zip(bottom_acc, vals)]
    bottom.set_ylabel("share of the time, %")
    bottom.set_xlabel("n")
    bottom.legend(fontsize=7, ncol=5, loc="upper center", bbox_to_anchor=(0.5, -0.3))
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("csv", nargs="+", type=Path)
    ap.add_argument("--domain", default="blocksworld")
    ap.add_argument("--method", default="ours")
    ap.add_argument("--out", type=Path)
    args = ap.parse_args(argv)
    missing = [str(p) for p in args.csv if not p.is_file()]
    if missing:
        print(f"scale_plot: no such results file: {', '.join(missing)}", file=sys.stderr)
        return 3
    summary = summarise(load(args.csv, args.domain, args.method))
    if not summary:
        print(f"scale_plot: no rows of domain {args.domain} and method {args.method}", file=sys.stderr)
        return 3
    c, p = fit(summary)
    text = table(summary, c, p)
    print(text, end="")
    if args.out:
        args.out.mkdir(parents=True, exist_ok=True)
        (args.out / "scale.md").write_text(text, encoding="utf-8")
        plot(summary, c, p, args.out / "scale.png", f"{args.domain}, {args.method}: time against n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
