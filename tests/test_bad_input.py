"""Bad PDDL: each file in tests/bad_pddl/ with the error message it must produce, pinned."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest

from kinotamp.cli import ExitCode, main
from kinotamp.domains import DOMAINS
from kinotamp.errors import PDDLError
from kinotamp.symbolic.pddl import load_task, parse_domain

BAD = Path(__file__).parent / "bad_pddl"

# file -> (line:col or None, message pattern)
DOMAIN_CASES = {
    "unbalanced_open.pddl": ("1:1", r"unbalanced parentheses: '\(' is never closed"),
    "unbalanced_close.pddl": ("3:1", r"unbalanced parentheses: '\)' without a matching '\('"),
    "unknown_predicate.pddl": (
        "5:20",
        r"unknown predicate 'q' in the precondition of 'a'; declared predicates: p",
    ),
    "unknown_type.pddl": ("4:24", r"unknown type 'blok'; declared types: block, object"),
    "wrong_arity.pddl": ("4:19", r"predicate 'on' takes 2 arguments, found 1 in the precondition of 'a'"),
    "unknown_variable.pddl": ("4:25", r"unknown variable '\?z' in the precondition of 'a'; parameters: \?x"),
    "undeclared_negative.pddl": (
        "5:31",
        r"negative literal in the precondition of 'a' needs ':negative-preconditions'",
    ),
    "undeclared_typing.pddl": ("3:22", r"typed list used but ':typing' is not declared"),
    "unsupported_requirement.pddl": (
        "2:26",
        r"requirement ':adl' is not supported; kinotamp supports :strips",
    ),
    "disjunction.pddl": (
        "4:20",
        r"'or' in the precondition of 'a' is not supported \(it needs :disjunctive-preconditions\)",
    ),
    "duplicate_action.pddl": ("6:12", r"action 'a' declared twice"),
    "misspelt_field.pddl": ("5:5", r"unknown action field ':effects' in action 'a'; expected ':parameters'"),
    "empty.pddl": ("1:1", r"empty file, expected '\(define \(domain"),
    "only_comment.pddl": ("1:1", r"empty file"),
    "binary.pddl": (None, r"binary file, expected PDDL text"),
}

PROBLEM_CASES = {
    "goal_missing_object.problem.pddl": ("blocksworld", "5:16", r"unknown object 'c' in :goal"),
    "init_wrong_arity.problem.pddl": (
        "blocksworld",
        "4:22",
        r"predicate 'on-table' takes 1 argument, found 2 in :init",
    ),
    "init_unknown_predicate.problem.pddl": (
        "blocksworld",
        "4:23",
        r"unknown predicate 'ontable' in :init; declared predicates: arm-empty, clear",
    ),
    "wrong_domain_name.problem.pddl": (
        "blocksworld",
        "2:12",
        r"problem is for domain 'blocks', but the domain file declares 'blocksworld-original'",
    ),
    "duplicate_object.problem.pddl": ("blocksworld", "3:17", r"object 'a' declared twice"),
    "goal_variable.problem.pddl": (
        "blocksworld",
        "5:16",
        r"variable '\?b' in :goal, expected an object name",
    ),
    "missing_goal.problem.pddl": ("blocksworld", None, r"missing '\(:goal \.\.\.\)' section"),
    "kitchen_unknown_food.problem.pddl": ("kitchen", "5:18", r"unknown object 'tomato' in :goal"),
    "kitchen_unknown_type.problem.pddl": (
        "kitchen",
        "3:19",
        r"unknown type 'pot' of object 'pan'; declared types: object, phys",
    ),
    "kitchen_type_mismatch.problem.pddl": (
        "kitchen",
        "3:35",
        r"argument 'egg' of 'on' has type 'object', expected 'phys' in :init",
    ),
}


def _pattern(name: str, pos: str | None, msg: str) -> str:
    where = re.escape(str(BAD / name)) + (f":{pos}" if pos else "")
    return f"^{where}: (?:{msg})"


@pytest.mark.parametrize("name", sorted(DOMAIN_CASES))
def test_bad_domain(name):
    pos, msg = DOMAIN_CASES[name]
    with pytest.raises(PDDLError, match=_pattern(name, pos, msg)):
        parse_domain(BAD / name)


@pytest.fixture(scope="module")
def shipped(tmp_path_factory):
    out = {}
    for d in DOMAINS:
        p = tmp_path_factory.mktemp(d) / "domain.pddl"
        p.write_text(DOMAINS[d].domain_text())
        out[d] = p
    return out


@pytest.mark.parametrize("name", sorted(PROBLEM_CASES))
def test_bad_problem(name, shipped):
    dom_name, pos, msg = PROBLEM_CASES[name]
    with pytest.raises(PDDLError, match=_pattern(name, pos, msg)):
        load_task(shipped[dom_name], BAD / name)


def test_there_are_enough_bad_files():
    files = {p.name for p in BAD.glob("*.pddl")}
    assert files == set(DOMAIN_CASES) | set(PROBLEM_CASES)
    assert len(files) >= 12


def test_missing_file_and_directory(tmp_path):
    with pytest.raises(PDDLError, match=rf"^{re.escape(str(tmp_path / 'nope.pddl'))}: file not found$"):
        parse_domain(tmp_path / "nope.pddl")
    with pytest.raises(PDDLError, match=r"is a directory, expected a PDDL file"):
        parse_domain(tmp_path)


def test_problem_given_as_domain(shipped, tmp_path):
    dom, prob = DOMAINS["blocksworld"].write(3, 0, tmp_path)
    with pytest.raises(
        PDDLError,
        match=r":1:9: expected '\(domain NAME\)', found '\(problem \.\.\.\)' "
        r"\(this looks like a problem file\)",
    ):
        parse_domain(prob)


def test_cli_prints_one_line_and_exit_code(shipped, capsys):
    code = main(["graph", str(shipped["blocksworld"]), str(BAD / "goal_missing_object.problem.pddl")])
    err = capsys.readouterr().err
    assert code == ExitCode.BAD_INPUT == 3
    assert err.count("\n") == 1 and "Traceback" not in err
    assert (
        err.startswith("kinotamp: error: ")
        and "goal_missing_object.problem.pddl:5:16: unknown object 'c'" in err
    )


def test_cli_bad_domain_in_a_subprocess_has_no_traceback(tmp_path):
    proc = subprocess.run(
        [sys.executable, "-m", "kinotamp.cli", "graph", str(BAD / "binary.pddl"), str(BAD / "empty.pddl")],
        capture_output=True,
        text=True,
    )
    assert proc.returncode == 3
    assert "Traceback" not in proc.stderr and "binary file" in proc.stderr
    assert proc.stdout == ""


def test_unsolvable_problem_has_its_own_exit_code(shipped, tmp_path, capsys):
    prob = tmp_path / "u.pddl"
    prob.write_text(
        "(define (problem u) (:domain blocksworld-original) (:objects a b)"
        " (:init (arm-empty) (on-table a) (on-table b) (clear a) (clear b))"
        " (:goal (and (on a b) (on b a))))"
    )
    code = main(["graph", str(shipped["blocksworld"]), str(prob), "--json", str(tmp_path / "g.json")])
    assert code == ExitCode.UNSOLVABLE == 4
    assert "unsolvable" in capsys.readouterr().err
    assert not (tmp_path / "g.json").exists()  # nothing half-written
