"""Why a search found no plan: where its time went, what failed most, against what, and what to try.

:func:`explain` reads the documents a run writes (``tree.json``, ``graph.json``, ``stats.json``,
``scene.json``, as dicts) and returns plain data, so that the CLI's summary, ``stats.json``, the
report page and a guide can all use the same explanation:

- ``summary``: one sentence;
- ``time``: the stages that took the most time, with their share;
- ``failures``: the actions that failed most, each with its count, its violation categories, an
  example and the blocking geometry named with its position ("forearm against blue at (0.52, 0.31)");
- ``explored``: how much of the discrete state graph the tree reached;
- ``suggestions``: what to try (more time, a larger put-down area, more plans, another guide).
"""

from __future__ import annotations

from collections import Counter, defaultdict
from dataclasses import dataclass, field
from typing import Any

from kinotamp.model.atoms import Atom

__all__ = ["explain", "explanation_lines"]

ROBOT_HINTS = ("link", "pad_", "palm", "finger", "gripper", "shoulder", "elbow", "wrist", "forearm", "arm")


def _is_robot(name: str) -> bool:
    return any(h in name for h in ROBOT_HINTS)


def _positions(node: dict, scene: dict) -> dict[str, tuple[float, float]]:
    pos = {n: (round(p[0], 2), round(p[1], 2)) for n, p in node["continuous_state"]["objects"].items()}
    for f in [*scene.get("fixtures", []), scene.get("table") or {}]:
        if "pos" in f:
            pos.setdefault(f.get("name", "table"), (round(f["pos"][0], 2), round(f["pos"][1], 2)))
    for r in scene.get("regions", []):
        pos.setdefault(r["name"], (round(r["center"][0], 2), round(r["center"][1], 2)))
    return pos


def _kind_label(kind: str, cause: str | None) -> str:
    from kinotamp.motion.feedback import ViolationKind

    try:
        label = ViolationKind(kind).label
    except ValueError:
        label = kind
    return f"{label} ({cause.replace('_', ' ')})" if cause else label


def explain(tree: dict, graph: dict, stats: dict, scene: dict, status: str) -> dict:
    """The explanation of a run that did not solve (or of any run: failures are listed either way)."""
    nodes = tree["nodes"]
    tally = _tally(nodes, scene)
    failures = _failures(tally)
    reached = {n["discrete_state"]["graph_node"] for n in nodes}
    n_graph = len(graph.get("nodes", [])) or 1
    explored: dict[str, Any] = {
        "states_reached": len(reached),
        "graph_states": n_graph,
        "fraction": round(len(reached) / n_graph, 3),
        "closest_to_goal": min(
            (n["distance_to_goal"] for n in nodes if n["distance_to_goal"] is not None), default=None
        ),
    }
    stages = stats.get("stages_s", {})
    wall = stats.get("wall_s") or sum(stages.values()) or 1.0
    time = [
        {"stage": k, "seconds": round(v, 2), "share": round(v / wall, 3)}
        for k, v in sorted(stages.items(), key=lambda kv: -kv[1])[:4]
        if v > 0
    ]
    top = failures[0] if failures else None
    worst_states = [
        {"state": f"s{s}", "action": a, "failed": c} for (s, a), c in tally.by_state.most_common(5)
    ]
    symbolic = {
        "plans": stats.get("plans", len(graph.get("plans", []))),
        "replans": stats.get("replans", 0),
        "extensions": len(stats.get("graph_extensions", graph.get("extensions", []))),
    }
    return {
        "status": status,
        "summary": _summary(status, top, explored, n_graph),
        "time": time,
        "failures": failures,
        "worst_states": worst_states,
        "explored": explored,
        "symbolic": symbolic,
        "suggestions": _suggestions(status, top, tally, explored),
        "refused": [{"action": a, "why": w} for a, w in sorted(stats.get("refused_actions", {}).items())],
    }


@dataclass
class _Tally:
    """The failed refinements of a tree, counted: by action and kind, by (state, action), the
    objects they ran into (and where, and which robot parts touched them)."""

    by_action: dict[str, Counter] = field(default_factory=lambda: defaultdict(Counter))
    examples: dict[str, str] = field(default_factory=dict)
    blockers: dict[str, Counter] = field(default_factory=lambda: defaultdict(Counter))
    where: dict[tuple[str, str], tuple[float, float]] = field(default_factory=dict)
    by_state: Counter = field(default_factory=Counter)
    robot_parts: dict[tuple[str, str], Counter] = field(default_factory=lambda: defaultdict(Counter))


def _tally(nodes: list[dict], scene: dict) -> _Tally:
    """Count every failed refinement (an edge with a violation) of the tree's ``nodes``."""
    t = _Tally()
    for n in nodes:
        pos = _positions(n, scene)
        for e in n.get("edges", []):
            v = e.get("violation")
            if v is None:
                continue
            a = e["action"]
            key = _kind_label(v["kind"], v.get("cause"))
            t.by_action[a][key] += 1
            t.examples.setdefault(a, v["detail"])
            t.by_state[(n["discrete_state"]["graph_node"], a)] += 1
            args = Atom.parse(a).args  # an action "verb arg ..." read as an atom
            handled = args[0] if args else ""
            objs = [o for o in v.get("objects", []) if o and o != handled]
            for o in objs:
                if not _is_robot(o) and o in pos:
                    t.blockers[a][o] += 1
                    t.where.setdefault((a, o), pos[o])
                    for r in objs:
                        if _is_robot(r):
                            t.robot_parts[(a, o)][r] += 1
    return t


def _failures(t: _Tally) -> list[dict[str, Any]]:
    """The eight actions that failed most, each with its failure kinds, an example and the three
    objects it ran into most."""
    failures: list[dict[str, Any]] = []
    for a, kinds in sorted(t.by_action.items(), key=lambda kv: -sum(kv[1].values()))[:8]:
        total = sum(kinds.values())
        against = []
        for o, c in t.blockers[a].most_common(3):
            part = t.robot_parts[(a, o)].most_common(1)
            x, y = t.where[(a, o)]
            against.append(
                {"object": o, "times": c, "at": [x, y], "robot_part": part[0][0] if part else None}
            )
        failures.append(
            {
                "action": a,
                "failed": total,
                "kinds": dict(kinds.most_common()),
                "example": t.examples[a],
                "against": against,
            }
        )
    return failures


def _suggestions(status: str, top: dict | None, t: _Tally, explored: dict) -> list[str]:
    """What might help, from the status, the most frequent failure and how much was explored."""
    kinds_total: Counter = Counter()
    for k in t.by_action.values():
        kinds_total.update(k)
    suggestions = []
    if status == "timeout":
        suggestions.append("more time (--timeout): the search was still going when the limit came")
    if top and any(
        k.startswith(("goal configuration in collision", "no valid goal sample")) for k in top["kinds"]
    ):
        verb = Atom.parse(top["action"]).pred
        if verb.startswith(("put", "stack")):
            suggestions.append(
                f"more room where '{verb}' puts things (a larger put-down area in the domain's binding, "
                "or fewer objects there)"
            )
        else:
            suggestions.append(
                "the blocking objects named above are in the way: a plan that moves them first "
                "(more plans: -k, or a longer --timeout)"
            )
    if any(k.startswith("no IK solution") for k in kinds_total):
        suggestions.append("some targets are out of the arm's reach (see benchmarks/reach_map.py)")
    if status == "exhausted" and explored["fraction"] > 0.5:
        suggestions.append(
            "every reachable discrete state was tried: more plans (-k 100) give the graph other ways"
        )
    if status in ("exhausted", "timeout"):
        suggestions.append("another guide (--guide bfs, or --guide vlm with a model endpoint)")
    if not suggestions:
        suggestions.append("nothing failed often enough to blame; try another seed (--seed)")
    return suggestions


def _summary(status: str, top: dict | None, explored: dict, n_graph: int) -> str:
    """One line: the status, the most frequent failure and what it ran into, how much was reached."""
    if top is not None:
        ag = top["against"][0] if top["against"] else None
        blame = (
            ""
            if ag is None
            else f", most often against {ag['object']} at ({ag['at'][0]:.2f}, {ag['at'][1]:.2f})"
        )
        summary = (
            f"{status}: '{top['action']}' failed {top['failed']} times "
            f"({', '.join(f'{k} x{c}' for k, c in list(top['kinds'].items())[:2])}){blame}; the tree reached "
            f"{explored['states_reached']} of {n_graph} discrete states"
        )
    else:
        summary = (
            f"{status}: no refinement failed; the tree reached {explored['states_reached']} of "
            f"{n_graph} states"
        )
    if status == "timeout":  # the symbolic stage running out ends before the search (exit 5 too)
        summary = "out of time in refinement" + summary[len("timeout") :]
    return summary


def explanation_lines(why: dict) -> list[str]:
    """The explanation as short lines for a terminal."""
    out = [why["summary"]]
    if why["time"]:
        out.append(
            "time went to "
            + ", ".join(f"{t['stage']} {t['seconds']:.1f} s ({t['share']:.0%})" for t in why["time"])
        )
    for f in why["failures"][:5]:
        kinds = ", ".join(f"{k} x{c}" for k, c in f["kinds"].items())
        line = f"'{f['action']}' failed {f['failed']} times: {kinds}"
        if f["against"]:
            ag = f["against"][0]
            part = f"{ag['robot_part']} against " if ag["robot_part"] else "against "
            line += f"; {part}{ag['object']} at ({ag['at'][0]:.2f}, {ag['at'][1]:.2f}) x{ag['times']}"
        out.append(line)
    ex = why["explored"]
    out.append(
        f"explored {ex['states_reached']} of {ex['graph_states']} discrete states "
        f"(closest: {ex['closest_to_goal']} actions from a goal)"
    )
    sym = why.get("symbolic")
    if sym:
        out.append(
            f"symbolic layer: {sym['plans']} plans from the start, {sym['replans']} replanning calls, "
            f"{sym['extensions']} graph extensions"
        )
    refused = why.get("refused") or []
    if refused:
        first = refused[0]
        more = f" (and {len(refused) - 1} more like it)" if len(refused) > 1 else ""
        out.append(f"refused before planning, never tried: '{first['action']}': {first['why']}{more}")
    out += [f"try: {s}" for s in why["suggestions"]]
    return out
