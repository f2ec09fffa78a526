"""Domain folders: the binding's schema, its errors (file, field, valid values; exit 3), the
catalogue and the geometric tests behind the predicates."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest
from tests.test_readme_domain import walkthrough

from kinotamp.domains import registry
from kinotamp.domains.binding import TESTS, read_binding
from kinotamp.errors import DomainError

SRC = str(Path(__file__).resolve().parents[1] / "src")


def _folder(tmp_path: Path, binding: str | None = None) -> Path:
    files, _ = walkthrough()
    for name, text in files.items():
        (tmp_path / name).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / name).write_text(text, encoding="utf-8")
    if binding is not None:
        (tmp_path / "my-gripper" / "binding.toml").write_text(binding, encoding="utf-8")
    return tmp_path / "my-gripper"


def _edit(tmp_path: Path, old: str, new: str) -> Path:
    files, _ = walkthrough()
    text = files["my-gripper/binding.toml"]
    assert old in text
    return _folder(tmp_path, text.replace(old, new))


def test_the_walkthrough_binding_reads(tmp_path):
    b = read_binding(_folder(tmp_path))
    assert (b.name, b.robot, b.pddl_names) == ("my-gripper", "iiwa", ("gripper-typed",))
    assert b.GEOMETRIC == ("at", "carry", "free")
    assert b.kinds == {"rooma": "regions", "roomb": "regions"}
    assert b.actions["drop"].target == 1 and b.actions["pick"].support == 1


@pytest.mark.parametrize(
    ("old", "new", "message"),
    [
        (
            'at = "rests-on"',
            'atx = "rests-on"',
            r"binding.toml: predicates.atx: the domain has no predicate 'atx'; its predicates: at, carry, "
            r"free",
        ),
        (
            'at = "rests-on"',
            'at = "sits-on"',
            r"binding.toml: predicates.at: unknown geometric test 'sits-on'; valid: rests-on, on-object",
        ),
        (
            'carry = "held"',
            'carry = "on-object"',
            r"predicates.carry: test 'on-object' takes 2 argument\(s\) but 'carry' has 1; tests with 1: "
            r"on-table, held",
        ),
        (
            "[actions.drop]",
            "[actions.jump]",
            r"binding.toml: actions.jump: the domain has no action 'jump'; its actions: drop, pick",
        ),
        (
            'primitive = "pick"',
            'primitive = "grab"',
            r"actions.pick.primitive: unknown primitive 'grab'; valid: pick, place, push, open, close, none",
        ),
        (
            'on = "?r"',
            'on = "?room"',
            r"actions.drop.on: '\?room' is not a parameter of 'drop'; valid: \?b, \?r or 'table'",
        ),
        ('robot = "iiwa"\n', "", r"binding.toml: domain.robot: missing"),
        (
            "[objects]",
            "[object]",
            r"binding.toml: object: unknown field; valid: domain, objects, predicates, actions",
        ),
        ("summary =", "sumary =", r"domain.sumary: unknown field; valid: name, pddl"),
    ],
)
def test_bad_bindings_name_file_field_and_valid_values(tmp_path, old, new, message):
    folder = _edit(tmp_path, old, new)
    with pytest.raises(DomainError, match=message):
        read_binding(folder)


def test_an_unbound_action_is_refused(tmp_path):
    files, _ = walkthrough()
    text = files["my-gripper/binding.toml"].split("[actions.drop]")[0]
    with pytest.raises(DomainError, match=r"actions.drop: missing: every action needs a primitive"):
        read_binding(_folder(tmp_path, text))


def test_bad_toml_and_missing_files(tmp_path):
    with pytest.raises(DomainError, match=r"binding.toml: not valid TOML"):
        read_binding(_folder(tmp_path, "[domain\nname = 1"))
    (tmp_path / "empty").mkdir()
    with pytest.raises(DomainError, match=r"empty/binding.toml: missing"):
        read_binding(tmp_path / "empty")


def test_cli_bad_binding_exit_3_one_line(tmp_path):
    folder = _edit(tmp_path, 'at = "rests-on"', 'at = "sits-on"')
    p = subprocess.run(
        [
            sys.executable,
            "-m",
            "kinotamp.cli",
            "solve",
            "--domain-dir",
            str(folder),
            "--problem-file",
            str(tmp_path / "problem.pddl"),
            "--scene",
            str(tmp_path / "scene.json"),
            "--out",
            str(tmp_path / "out"),
        ],
        capture_output=True,
        text=True,
        env={**os.environ, "PYTHONPATH": SRC},
    )
    assert p.returncode == 3
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and "binding.toml: predicates.at: unknown geometric test 'sits-on'" in lines[0]
    assert "Traceback" not in p.stderr and not (tmp_path / "out").exists()


def test_kinotamp_domains_lists_name_robot_summary():
    p = subprocess.run(
        [sys.executable, "-m", "kinotamp.cli", "domains"],
        capture_output=True,
        text=True,
        env={**os.environ, "PYTHONPATH": SRC},
    )
    assert p.returncode == 0
    rows = {line.split()[0]: line.split()[1] for line in p.stdout.splitlines()}
    assert rows["blocksworld"] == "pr2" and rows["kitchen"] == "iiwa"
    assert "restack" in next(line for line in p.stdout.splitlines() if line.startswith("blocksworld"))


def test_no_code_outside_a_domain_folder_names_a_domain():
    root = Path(SRC) / "kinotamp"
    names = [p.parent.name for p in (root / "domains").glob("*/binding.toml")]
    offenders = []
    for f in (
        "domains/registry.py",
        "domains/binding/__init__.py",
        "domains/binding/values.py",
        "domains/binding/reading.py",
        "domains/binding/geometric.py",
        "domains/binding/primitives.py",
        "domains/binding/functions.py",
        "world/scene/__init__.py",
        "world/scene/parts.py",
        "world/scene/description.py",
        "world/scene/fields.py",
        "world/scene/layout.py",
        "search/planner.py",
        "search/replanning.py",
        "search/bookkeeping.py",
        "search/solution.py",
        "search/expand.py",
        "search/replay.py",
        "bench/runner.py",
        "bench/methods.py",
    ):
        text = (root / f).read_text()
        offenders += [f"{f}: {n}" for n in names if f'"{n}"' in text or f"'{n}'" in text]
    assert not offenders


def test_entry_point_domains_join_the_catalogue(tmp_path, monkeypatch):
    folder = _folder(tmp_path)

    class EP:
        name, value, dist = "mine", "mine:folder", None

        def load(self):
            return lambda: [folder]

    import importlib.metadata as md

    monkeypatch.setattr(
        md, "entry_points", lambda group=None: [EP()] if group == registry.ENTRY_POINT_GROUP else []
    )
    registry._catalogue.cache_clear()
    try:
        cat = registry.catalogue()
        assert cat["my-gripper"].origin.startswith("installed") and cat["my-gripper"].robot == "iiwa"
        assert registry.domain_for_pddl("gripper-typed").name == "my-gripper"
    finally:
        registry._catalogue.cache_clear()


def test_unknown_pddl_domain_names_what_is_bound():
    with pytest.raises(
        DomainError, match=r"no motion binding for PDDL domain 'towers'; kinotamp binds .*blocksworld"
    ):
        registry.domain_for_pddl("towers")


@pytest.mark.slow
def test_geometric_tests_on_a_blocksworld_world(tmp_path):
    from kinotamp.world.mujoco_world import World

    spec = registry.get_domain("blocksworld")
    inst = spec.generate(3, 0)
    world = World(spec.scene_for(inst))
    stack = max(inst.init, key=len)
    b = read_binding(spec.folder)
    extra = (
        '\n[predicates]\nup = "upright"\nnear = { test = "near", distance = 0.01 }\nfree = "clear"\n'
        'held = "held"\nempty = "hand-empty"\ntab = "on-table"\nonx = "rests-on"\nmine = "tests_mod:always"\n'
    )
    d = tmp_path / "probe"
    d.mkdir()
    preds = "(up ?x) (near ?x ?y) (free ?x) (held ?x) (empty) (tab ?x) (onx ?x ?y) (mine ?x)"
    (d / "domain.pddl").write_text(
        f"(define (domain probe) (:predicates {preds}) (:action noop :parameters (?x) "
        ":precondition (up ?x) :effect (free ?x)))"
    )
    (d / "tests_mod.py").write_text("def always(world, held, x):\n    return x.startswith('r')\n")
    (d / "binding.toml").write_text(
        '[domain]\nrobot = "pr2"\n' + extra + '[actions.noop]\nprimitive = "none"\n'
    )
    probe = read_binding(d)
    atoms = probe.abstract(world)
    blocks = world.object_names
    assert (
        {f"(up {x})" for x in blocks} <= atoms
        and "(empty)" in atoms
        and not any("(held " in a for a in atoms)
    )
    assert f"(tab {stack[0]})" in atoms and f"(onx {stack[1]} {stack[0]})" in atoms
    assert f"(free {stack[-1]})" in atoms and f"(free {stack[0]})" not in atoms
    same_stack = {f"(near {x} {y})" for st in inst.init for x in st for y in st if x != y}
    assert {a for a in atoms if a.startswith("(near ")} == same_stack
    assert {a for a in atoms if a.startswith("(mine ")} == {
        f"(mine {x})" for x in blocks if x.startswith("r")
    }
    assert set(TESTS) >= {
        "rests-on",
        "in-region",
        "inside",
        "on-table",
        "held",
        "hand-empty",
        "clear",
        "upright",
        "near",
    }
    assert b.abstract(world) == frozenset(a for a in b.abstract(world))  # deterministic


@pytest.mark.slow
def test_an_installed_guide_and_a_folder_domain_solve(tmp_path, monkeypatch):
    """A guide from the kinotamp.guides entry point group drives the search of a folder domain."""
    import importlib.metadata as md

    from kinotamp.config import GUIDE_ENTRY_POINTS, PlannerConfig
    from kinotamp.guide.bfs import BFSGuide
    from kinotamp.search.planner import solve

    calls = []

    class Counting(BFSGuide):
        def choose_successor(self, *a, **k):
            calls.append(1)
            return super().choose_successor(*a, **k)

    class EP:
        name, value, dist = "counting", "x:Counting", None

        def load(self):
            return Counting

    real = md.entry_points
    monkeypatch.setattr(
        md, "entry_points", lambda group=None: [EP()] if group == GUIDE_ENTRY_POINTS else real(group=group)
    )
    folder = _folder(tmp_path)
    spec = registry.load_domain_dir(folder)
    registry.register(spec)
    from kinotamp.world.scene import load_scene

    scene = spec.stamp(load_scene(tmp_path / "scene.json"))
    sol = solve(
        folder / "domain.pddl",
        tmp_path / "problem.pddl",
        scene=scene,
        config=PlannerConfig(guide="counting", workers=1, timeout=120),
    )
    assert sol.solved and len(sol.steps) == 4 and calls
