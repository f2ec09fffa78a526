"""The core model's values: atoms parsed once, printed canonically, equal to their text."""

from __future__ import annotations

import json
import pickle

import pytest

from kinotamp.model import Atom, atom_objects


def test_an_atom_knows_its_parts_and_prints_as_pddl():
    a = Atom.parse("( on  b1 b2 )")
    assert (a.pred, a.args) == ("on", ("b1", "b2"))
    assert str(a) == "(on b1 b2)" and a == Atom("on", "b1", "b2")
    assert Atom.parse(a) is a
    assert Atom.parse("(handempty)").args == ()


def test_an_atom_is_its_text_in_sets_json_and_order():
    a = Atom("on", "b1", "b2")
    assert a == "(on b1 b2)" and hash(a) == hash("(on b1 b2)")
    assert frozenset({a, "(clear b1)"}) == frozenset({"(on b1 b2)", Atom("clear", "b1")})
    assert json.dumps(sorted([a, "(clear b1)"])) == '["(clear b1)", "(on b1 b2)"]'


def test_an_atom_pickles_and_cannot_be_changed():
    a = Atom("on", "b1", "b2")
    b = pickle.loads(pickle.dumps(a))
    assert b == a and isinstance(b, Atom) and b.args == ("b1", "b2")
    with pytest.raises(AttributeError, match="immutable"):
        a.pred = "clear"  # type: ignore[misc]


@pytest.mark.parametrize("bad", ["", "()", "  "])
def test_a_text_that_is_no_atom_is_refused(bad):
    with pytest.raises(ValueError, match="not an atom"):
        Atom.parse(bad)


def test_a_part_with_a_space_or_bracket_is_refused():
    with pytest.raises(ValueError, match="single words"):
        Atom("on", "b 1")


def test_atom_objects_in_order_of_first_mention_with_signs():
    assert atom_objects(["+(on a b)", "-(clear c)", "(on b a)"]) == ("a", "b", "c")
