"""The A/B wrapper of scale-eval5 (run at commit 3d8d834, where the SAS replanner was in):

    .venv/bin/python ab.py {nosleep|translator} solve blocksworld --n 20 --seed S --workers 1 ...

``nosleep`` turns MuJoCo's sleeping islands off; ``translator`` puts Fast Downward's translator
back into replanning (the grounded PDDL through the driver, as before 7c8e077).
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path


def _translator_replan(task, query, timeout):
    import kinotamp.symbolic.replan as rp
    from kinotamp.symbolic.topk import TopKResult, TopKStatus, plan_satisficing

    if task.is_goal(query.state):
        return TopKResult(TopKStatus.SOLVED, ((),), (0.0,), 0.0, "the state already satisfies the goal")
    g = rp.grounded_pddl(task, query)
    with tempfile.TemporaryDirectory(prefix="kinotamp-replan-") as tmp:
        dom, prob = Path(tmp) / "domain.pddl", Path(tmp) / "problem.pddl"
        dom.write_text(g.domain)
        prob.write_text(g.problem)
        result = plan_satisficing(dom, prob, timeout, ("--invariant-generation-max-candidates", "0"))
    if not result.plans:
        return result
    plan = tuple(rp._name(g.actions, a) for a in result.plans[0])
    return TopKResult(result.status, (plan,), (float(len(plan)),), result.seconds, "one plan by replanning")


def main() -> int:
    variant = sys.argv[1]
    if variant == "nosleep":
        import kinotamp.world.mujoco_world as mw

        mw.SLEEP = False
    elif variant == "translator":
        import kinotamp.symbolic.replan as rp

        rp.replan = _translator_replan
    from kinotamp.cli import main as cli

    return cli(sys.argv[2:])


if __name__ == "__main__":
    raise SystemExit(main())
