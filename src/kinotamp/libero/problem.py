"""A LIBERO task as a kinotamp problem: a domain folder (``domain.pddl`` + ``binding.toml``) and a
``problem.pddl`` written from the task's BDDL, over the scene objects of
:mod:`kinotamp.libero.scene`.

The domain is pick and place with LIBERO's two goal predicates: ``(on ?o ?s)`` (on the table or
on another object: the binding's ``rests-on`` test) and ``(in ?o ?c)`` (in a container: released
above it, over its contain region; see :mod:`kinotamp.libero.scene`). A goal
``(In a X_contain_region)`` names the container object X; ``(On a R)`` with R a region of the
table is ``(on a table)``.
"""

from __future__ import annotations

from pathlib import Path

from kinotamp.libero.bddl_task import BddlTask, LiberoError, check_goal

__all__ = ["DOMAIN_PDDL", "fixture_perches", "goal_containers", "goal_places", "write_problem"]

DOMAIN_PDDL = """; kinotamp's view of a LIBERO pick-and-place task: move items onto places (the table,
; the objects a goal puts something on) and into containers, one at a time. A place is not moved.
(define (domain libero)
  (:requirements :strips :typing)
  (:types place item container - object)
  (:constants table - place)
  (:predicates (on ?o - item ?s - place) (in ?o - item ?c - container)
               (holding ?o - item) (hand-empty) (clear ?s - place))
  (:action pick
    :parameters (?o - item ?s - place)
    :precondition (and (on ?o ?s) (hand-empty))
    :effect (and (holding ?o) (clear ?s) (not (on ?o ?s)) (not (hand-empty))))
  (:action pick-from
    :parameters (?o - item ?c - container)
    :precondition (and (in ?o ?c) (hand-empty))
    :effect (and (holding ?o) (not (in ?o ?c)) (not (hand-empty))))
  (:action place
    :parameters (?o - item ?s - place)
    :precondition (and (holding ?o) (clear ?s))
    :effect (and (on ?o ?s) (hand-empty) (not (holding ?o)) (not (clear ?s)) (clear table)))
  (:action put-in
    :parameters (?o - item ?c - container)
    :precondition (holding ?o)
    :effect (and (in ?o ?c) (hand-empty) (not (holding ?o)))))
"""

_BINDING = """# kinotamp's binding of one LIBERO task (written by kinotamp libero solve).
[domain]
name = "libero"
pddl_names = ["libero"]
robot = "{robot}"
summary = "a LIBERO pick-and-place task in its own scene (kinotamp libero solve)"

# a goal container is planned as a drop onto a region above its walls, and a place the goal
# does not move (a plate) is a region at its top (kinotamp.libero.scene)
[objects]
tables = ["table"]
regions = [{containers}]

[predicates]
on = "rests-on"
in = "rests-on"
holding = "held"
hand-empty = "hand-empty"

[actions.pick]
primitive = "pick"
object = "?o"
support = "?s"

[actions.pick-from]
primitive = "pick"
object = "?o"
support = "?c"

[actions.place]
primitive = "place"
object = "?o"
on = "?s"

[actions.put-in]
primitive = "place"
object = "?o"
on = "?c"
"""


def goal_containers(task: BddlTask) -> dict[str, str]:
    """The containers the goal puts things into: region name -> the object it belongs to."""
    out = {}
    regions = {r.site: r for r in task.regions}
    for a in task.goal:
        if a.pred == "in" and len(a.args) == 2:
            r = regions.get(a.args[1])
            if r is None or r.target not in task.objects:
                valid = sorted(s for s, g in regions.items() if g.target in task.objects)
                raise LiberoError(
                    f"{task.source}:{a.line}: {a}: '{a.args[1]}' is no contain region of an object; "
                    f"regions of objects: {', '.join(valid) or 'none'}"
                )
            out[a.args[1]] = r.target
    return out


def goal_places(task: BddlTask, objects: set[str]) -> set[str]:
    """The objects of ``objects`` that something stands on, now or in the goal, and that the goal
    does not move (a plate, a box a bowl stands on): places, which the plan never moves."""
    under = {a.args[1] for a in (*task.goal, *task.init) if a.pred == "on" and len(a.args) == 2}
    moved = {a.args[0] for a in task.goal if a.args}
    return (under & objects) - moved


def fixture_perches(task: BddlTask, items: set[str]) -> dict[str, str]:
    """The regions of fixtures other than the table that the ``:init`` stands one of ``items`` on
    or in (a bowl on the stove's cook region, on the cabinet's top, in its open drawer): region ->
    that item. Each becomes a
    place of its own under the item (:func:`kinotamp.libero.scene.scene_from_export`), which the
    goal never names."""
    regions = {r.site: r for r in task.regions}
    out = {}
    for a in task.init:
        if a.pred not in ("on", "in") or len(a.args) != 2 or a.args[0] not in items or a.args[1] in items:
            continue
        target = regions[a.args[1]].target if a.args[1] in regions else a.args[1]
        if target in task.fixtures and not _is_table(task, a.args[1], target):
            out[a.args[1]] = a.args[0]
    return out


def _is_table(task: BddlTask, name: str, target: str) -> bool:
    """Whether region (or fixture) ``name`` of fixture ``target`` is the table kinotamp plans on:
    a table fixture (table, kitchen_table, living_room_table, ...) or the floor."""
    kind = task.fixtures.get(target, "")
    return kind == "table" or kind.endswith("_table") or target == "floor" or name.startswith("floor_")


def _place(task: BddlTask, name: str, items: set[str], line: int) -> str:
    """The PDDL place an On atom's second argument names: an object, or the table (a table
    region or the table itself)."""
    if name in items:
        return name
    regions = {r.site: r for r in task.regions}
    target = regions[name].target if name in regions else name
    if _is_table(task, name, target):
        return "table"
    raise LiberoError(
        f"{task.source}:{line}: (On ... {name}): kinotamp places on the table and on objects only; "
        f"'{name}' is on '{target}'"
    )


def write_problem(
    task: BddlTask,
    items: list[str],
    containers: dict[str, str],
    folder: Path,
    robot: str = "panda",
    static_places: tuple[str, ...] = (),
) -> tuple[Path, Path]:
    """``folder/domain/`` (domain.pddl, binding.toml) and ``folder/problem.pddl`` for the task;
    ``items``: the movable scene objects, ``containers``: contain region -> container object,
    ``static_places``: places that are regions of the scene (:func:`goal_places`, planned as
    static supports). ``robot``: the robot's name or robot file. Returns the domain folder and
    the problem file."""
    check_goal(task)
    # the objects something stands on, now or in the goal: places, not moved
    item_set = set(items) | set(static_places)
    places = sorted(
        {
            a.args[1]
            for a in (*task.goal, *task.init)
            if a.pred in ("on", "in") and a.args[1:2] and a.args[1] in item_set
        }
    )
    movable = [o for o in items if o not in places]
    cont = sorted(set(containers.values()))
    supports = [*cont, *sorted(static_places)]  # the binding's regions
    init = _init(task, movable, item_set, places)
    goal = []
    for a in task.goal:
        if a.pred == "in":
            goal.append(f"(in {a.args[0]} {containers[a.args[1]]})")
        else:
            goal.append(f"(on {a.args[0]} {_place(task, a.args[1], item_set, a.line)})")
    dom = folder / "domain"
    dom.mkdir(parents=True, exist_ok=True)
    (dom / "domain.pddl").write_text(DOMAIN_PDDL, encoding="utf-8")
    (dom / "binding.toml").write_text(
        _BINDING.format(containers=", ".join(f'"{c}"' for c in supports), robot=robot), encoding="utf-8"
    )
    objs = " ".join(movable) + " - item"
    objs += f" {' '.join(places)} - place" if places else ""
    objs += f" {' '.join(cont)} - container" if cont else ""
    problem = (
        f"; {task.language}\n(define (problem {task.problem or 'libero'})\n  (:domain libero)\n"
        f"  (:objects {objs})\n  (:init {' '.join(init)})\n  (:goal (and {' '.join(goal)})))\n"
    )
    prob = folder / "problem.pddl"
    prob.write_text(problem, encoding="utf-8")
    return dom, prob


def _init(task: BddlTask, movable: list[str], item_set: set[str], places: list[str]) -> list[str]:
    """The problem's ``:init`` atoms: where each movable item stands (on a place, or in a fixture's
    region that is one, a drawer: :func:`fixture_perches`), which places are clear, the empty
    hand."""
    init = ["(hand-empty)"]
    below = set()
    for a in task.init:
        if a.args and a.args[0] in movable and (a.pred == "on" or (a.pred == "in" and a.args[1] in item_set)):
            s = _place(task, a.args[1], item_set, a.line)
            init.append(f"(on {a.args[0]} {s})")
            below.add(s)
    return [*init, *(f"(clear {p})" for p in places if p not in below), "(clear table)"]
