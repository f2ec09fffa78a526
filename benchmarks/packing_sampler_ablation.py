"""Packing with the plain corner-first placement sampler instead of the packing sampler 'tight':
where the PDDL says only "in the tray", how do the tree search (ours, ours-bfs) and plan-then-refine
(sequencing-first) fare when placements fail and must be revised?

The shipped packing folder is copied with ``pack = "corner"`` and solved as a user's domain folder
on evaluation seeds (default 3000-3009), each solved plan replayed in a fresh world; one CSV row per
run (``--out``/results.csv) and a summary on stdout.

    python benchmarks/packing_sampler_ablation.py --n 4 --timeout 120 \
--out benchmarks/results/packing-corner-ablation
"""

from __future__ import annotations

import argparse
import csv
import shutil
import statistics
import tempfile
from pathlib import Path

from kinotamp.bench.methods import run_method
from kinotamp.config import VLMConfig
from kinotamp.domains.registry import get_domain, load_domain_dir
from kinotamp.search.replay import replay
from kinotamp.symbolic.pddl import load_task


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=4)
    ap.add_argument("--seeds", type=int, nargs=2, default=[3000, 3010], metavar=("FROM", "TO"))
    ap.add_argument("--methods", default="ours,ours-bfs,sequencing-first")
    ap.add_argument("--timeout", type=float, default=120.0)
    ap.add_argument("--out", type=Path, required=True)
    args = ap.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    rows = []
    with tempfile.TemporaryDirectory(prefix="packing-corner-") as tmp:
        folder = Path(tmp) / "packing-corner"
        shutil.copytree(get_domain("packing").folder, folder)
        b = folder / "binding.toml"
        text = (
            b.read_text()
            .replace('name = "packing"', 'name = "packing-corner"')
            .replace('pack = "tight"', 'pack = "corner"')
        )
        b.write_text(text)
        spec = load_domain_dir(folder)
        for seed in range(*args.seeds):
            inst = spec.generate(args.n, seed)
            d = Path(tmp) / inst.name
            dom, prob = spec.write(args.n, seed, d)
            scene = spec.scene_for(inst)
            for m in args.methods.split(","):
                r = run_method(m, dom, prob, scene, seed, args.timeout, VLMConfig())
                ok = False
                if r.success and r.solution is not None:
                    ok = replay(scene, load_task(dom, prob), r.solution).ok
                row = {
                    "n": args.n,
                    "seed": seed,
                    "method": m,
                    "success": r.success and ok,
                    "status": r.status,
                    "planning_time_s": round(r.planning_time, 2),
                    "refinements": r.refinements,
                    "backtracks": r.backtracks,
                    "replay_ok": ok,
                }
                rows.append(row)
                print(row, flush=True)
    with (args.out / "results.csv").open("w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    for m in args.methods.split(","):
        got = [r for r in rows if r["method"] == m]
        ok = [r["planning_time_s"] for r in got if r["success"]]
        med = f"median {statistics.median(ok):.1f} s" if ok else "none solved"
        print(f"{m:18s} {len(ok)}/{len(got)} solved, {med}, refinements {sum(r['refinements'] for r in got)}")


if __name__ == "__main__":
    main()
