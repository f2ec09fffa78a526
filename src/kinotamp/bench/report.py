"""The benchmark's report: a markdown table laid out like the paper's Table I, and a plot.

Per method, domain and n: the success rate (%) and the mean planning time over the successful
runs ("Timeout" when none succeeded), with the paper's own numbers beside ours.
"""

from __future__ import annotations

import csv
from collections import defaultdict
from pathlib import Path

__all__ = ["summarise", "markdown_table", "plot", "read_rows", "read_paper"]

ORDER = ("ours", "ours-vlm", "ours-bfs", "sequencing-first", "llm3")
PAPER_NAMES = {"ours": "Ours (paper, GPT-4o)", "ours-bfs": "Ours w/o VLM backtrack (paper)",
               "pddlstream": "PDDLStream (paper)", "llm3": "LLM^3 (paper)"}  # fmt: skip


def read_rows(path: str | Path) -> list[dict]:
    with Path(path).open(newline="") as f:
        return list(csv.DictReader(f))


def read_paper(path: str | Path) -> dict:
    """``table1.csv``: (method, domain, n) -> (success %, mean time or None)."""
    out = {}
    for r in read_rows(path):
        t = r["mean_planning_time_s"]
        out[(r["method"], r["domain"], int(r["n"]))] = (float(r["success_rate_percent"]), float(t) if t else None)
    return out


def summarise(rows: list[dict]) -> dict:
    """(method, domain, n) -> (runs, successes, success %, mean time of successes or None, median)."""
    groups: dict = defaultdict(list)
    for r in rows:
        groups[(r["method"], r["domain"], int(r["n"]))].append(r)
    out = {}
    for key, rs in groups.items():
        ok = [float(r["planning_time_s"]) for r in rs if r["success"] in ("True", "true", "1")]
        mean = sum(ok) / len(ok) if ok else None
        med = sorted(ok)[len(ok) // 2] if ok else None
        out[key] = (len(rs), len(ok), 100.0 * len(ok) / len(rs), mean, med)
    return out


def _cell(rate: float, mean: float | None) -> str:
    return f"{rate:.0f}% / {'Timeout' if mean is None else f'{mean:.1f} s'}"


def markdown_table(rows: list[dict], paper: dict | None = None) -> str:
    s = summarise(rows)
    cols = sorted({(d, n) for (_, d, n) in s}, key=lambda x: (x[0], x[1]))
    domains = sorted({d for d, _ in cols})
    lines = ["Success rate and mean planning time over successful runs (\"Timeout\": none succeeded).", ""]
    header = "| method | " + " | ".join(f"{d} n={n}" for d, n in cols) + " |"
    lines += [header, "|" + "---|" * (len(cols) + 1)]
    methods = [m for m in ORDER if any(k[0] == m for k in s)] + sorted({k[0] for k in s} - set(ORDER))
    for m in methods:
        cells = []
        for d, n in cols:
            v = s.get((m, d, n))
            cells.append("" if v is None else _cell(v[2], v[3]) + f" ({v[1]}/{v[0]})")
        lines.append(f"| kinotamp {m} | " + " | ".join(cells) + " |")
    if paper:
        for pm, label in PAPER_NAMES.items():
            cells = []
            for d, n in cols:
                v = paper.get((pm, d, n))
                cells.append("" if v is None else _cell(*v))
            if any(cells):
                lines.append(f"| {label} | " + " | ".join(cells) + " |")
    lines.append("")
    lines.append(f"Domains: {', '.join(domains)}. kinotamp cells give (successes/runs). A run counts as a success "
                 "only when its plan also passed the replay in a fresh simulated world.")  # fmt: skip
    lines += _robustness_table(rows, cols, methods)
    return "\n".join(lines) + "\n"


def _robustness_table(rows: list[dict], cols, methods) -> list[str]:
    """Mean fraction of perturbed replays that reach the goal, per cell (runs that have one)."""
    vals: dict = defaultdict(list)
    for r in rows:
        if r.get("robustness") not in (None, ""):
            vals[(r["method"], r["domain"], int(r["n"]))].append(float(r["robustness"]))
    if not vals:
        return []
    lines = ["", "Robustness: mean fraction of perturbed open-loop replays of each solved plan that still reach "
             "the goal (kinotamp bench --robustness N; relative friction and mass spreads, start-pose shifts).", "",
             "| method | " + " | ".join(f"{d} n={n}" for d, n in cols) + " |", "|" + "---|" * (len(cols) + 1)]  # fmt: skip
    for m in methods:
        cells = []
        for d, n in cols:
            v = vals.get((m, d, n))
            cells.append("" if not v else f"{100 * sum(v) / len(v):.0f}% ({len(v)} plans)")
        if any(cells):
            lines.append(f"| kinotamp {m} | " + " | ".join(cells) + " |")
    return lines


def plot(rows: list[dict], path: str | Path, paper: dict | None = None) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    s = summarise(rows)
    domains = sorted({d for (_, d, _) in s})
    fig, axes = plt.subplots(2, len(domains), figsize=(5.5 * len(domains), 7), squeeze=False)
    methods = sorted({m for (m, _, _) in s}, key=lambda m: ORDER.index(m) if m in ORDER else 99)
    for j, d in enumerate(domains):
        for m in methods:
            ns = sorted(n for (mm, dd, n) in s if mm == m and dd == d)
            axes[0][j].plot(ns, [s[(m, d, n)][2] for n in ns], "o-", label=f"kinotamp {m}")
            pts = [(n, s[(m, d, n)][3]) for n in ns if s[(m, d, n)][3] is not None]
            if pts:
                axes[1][j].plot(*zip(*pts), "o-", label=f"kinotamp {m}")
        if paper:
            for pm in ("ours", "pddlstream"):
                ns = sorted(n for (mm, dd, n) in paper if mm == pm and dd == d)
                if ns:
                    axes[0][j].plot(ns, [paper[(pm, d, n)][0] for n in ns], "x--", alpha=0.6, label=f"paper {pm}")
                    pts = [(n, paper[(pm, d, n)][1]) for n in ns if paper[(pm, d, n)][1] is not None]
                    if pts:
                        axes[1][j].plot(*zip(*pts), "x--", alpha=0.6, label=f"paper {pm}")
        axes[0][j].set_title(d)
        axes[0][j].set_ylabel("success rate (%)")
        axes[0][j].set_ylim(-5, 105)
        axes[1][j].set_ylabel("mean planning time of successes (s)")
        axes[1][j].set_yscale("log")
        axes[1][j].set_xlabel("n")
        sizes = sorted({n for (_, dd, n) in s if dd == d})
        for ax in axes[:, j]:
            ax.grid(alpha=0.3)
            ax.set_xticks(sizes)
    axes[0][0].legend(fontsize=8)
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp.png")
    fig.savefig(tmp, dpi=110)
    plt.close(fig)
    tmp.replace(path)
    return path
