"""Convert the paper's benchmark trials into kinotamp problem and scene files.

Source: the public repository accompanying Kwon & Kim's paper (``Minseo10/VLM-KTAMP``, MIT
licence), as copied to ``../shared/paper-instances``: the PDDL problems and, per trial, every
object's size and pose. Those facts are carried over unchanged; the table, robot, cameras, the
kitchen's sink, stove and distractors are kinotamp's own (the source gives no layout for them).

    .venv/bin/python benchmarks/convert_paper_instances.py [--src ../shared/paper-instances]

writes ``benchmarks/instances/paper/{blocksworld,kitchen}/`` with ``domain.pddl`` (kinotamp's
shipped domain, which the paper's problem files run against), ``problems/*.pddl``,
``scenes/<problem>_t<trial>.json`` and ``index.json`` (one entry per trial).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import shutil
from pathlib import Path

import kinotamp  # noqa: F401  (sets MUJOCO_GL before anything imports MuJoCo)
from kinotamp.domains import DOMAINS
from kinotamp.domains.registry import build_scene_for, check_scene_against
from kinotamp.fileio import write_text_atomic
from kinotamp.symbolic.pddl import load_task
from kinotamp.world.scene import Box

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "benchmarks" / "instances" / "paper"
SOURCES = {"blocksworld": "blocksworld_pr", "kitchen": "kitchen"}


def _rgba(domain: str, name: str):
    if domain == "blocksworld":
        from kinotamp.domains.blocksworld.scene import _rgba as block_rgba

        return block_rgba(name)
    from kinotamp.domains.kitchen.scene import FOOD_RGBA

    return FOOD_RGBA[name]


def convert(src: Path, domain: str) -> list[dict]:
    folder = src / "experiments" / SOURCES[domain] / "problem"
    meta = json.loads((folder / "problems_meta.json").read_text())
    out = OUT / domain
    if out.exists():
        shutil.rmtree(out)
    (out / "problems").mkdir(parents=True)
    (out / "scenes").mkdir()
    template = build_scene_for(domain, DOMAINS[domain].generate(3, 0))
    mass = template.objects[0].mass
    index = []
    for trial in meta:
        name = trial["problem_name"]
        problem = out / "problems" / f"{name}.pddl"
        if not problem.exists():
            shutil.copyfile(folder / f"{name}.pddl", problem)
        objects = []
        for obj, d in trial["objects"].items():
            x, y, z, w = d["pose"]["quaternion"]
            objects.append(
                Box(
                    obj,
                    tuple(d["size"]),
                    tuple(d["pose"]["position"]),
                    (w, x, y, z),
                    _rgba(domain, obj),
                    mass=mass,
                    friction=1.0,
                )
            )
        scene = dataclasses.replace(
            template, objects=tuple(objects), source=f"paper trial {name} #{trial['trial']}"
        )
        scene.validate_layout()
        dom_text = DOMAINS[domain].domain_text()
        (out / "domain.pddl").write_text(dom_text, encoding="utf-8")
        check_scene_against(scene, load_task(out / "domain.pddl", problem))
        scene_file = out / "scenes" / f"{name}_t{trial['trial']}.json"
        write_text_atomic(scene_file, scene.to_json())
        index.append(
            {
                "domain": domain,
                "n": trial["num"],
                "problem_index": trial["index"],
                "trial": trial["trial"],
                "name": f"{name}_t{trial['trial']}",
                "problem": f"problems/{name}.pddl",
                "scene": f"scenes/{scene_file.name}",
            }
        )
    index.sort(key=lambda e: (e["n"], e["problem_index"], e["trial"]))
    write_text_atomic(out / "index.json", json.dumps(index, indent=1) + "\n")
    return index


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--src", type=Path, default=ROOT.parent / "shared" / "paper-instances")
    args = ap.parse_args(argv)
    for domain in SOURCES:
        index = convert(args.src, domain)
        print(f"{domain}: {len(index)} trials -> {OUT / domain}")
    shutil.copyfile(args.src / "table1.csv", OUT / "table1.csv")
    shutil.copyfile(args.src / "LICENSE", OUT / "LICENSE")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
