"""Ground atoms as values: ``Atom("on", "a", "b")`` knows its predicate and arguments and prints
as ``(on a b)``.

An :class:`Atom` *is* its canonical text (a ``str`` subclass): it hashes, compares and sorts as
that text, so a state stays a ``frozenset`` that JSON writes, reads and orders exactly as before,
and states built from plain strings and from atoms are the same sets. What it adds is that the
parts are parsed once, where the atom is made (:meth:`Atom.parse`), and read as values after that
(``atom.pred``, ``atom.args``) instead of re-splitting the text at each use.
"""

from __future__ import annotations

import functools
from collections.abc import Iterable

__all__ = ["Atom", "atom_objects"]


class Atom(str):
    """A ground atom ``(pred arg1 arg2 ...)``; immutable, equal to its canonical text."""

    pred: str
    args: tuple[str, ...]

    def __new__(cls, pred: str, *args: str) -> Atom:
        if not pred or any(
            not isinstance(p, str) or not p or " " in p or "(" in p or ")" in p for p in (pred, *args)
        ):
            raise ValueError(f"an atom's predicate and arguments are single words, got {(pred, *args)!r}")
        self = super().__new__(cls, "(" + " ".join((pred, *args)) + ")")
        object.__setattr__(self, "pred", pred)
        object.__setattr__(self, "args", tuple(args))
        return self

    @classmethod
    def parse(cls, text: str) -> Atom:
        """The atom written ``text`` (``"(on a b)"``, spaces free); an :class:`Atom` is returned as is."""
        if isinstance(text, Atom):
            return text
        return _parse(text)

    def __setattr__(self, name: str, value: object) -> None:
        raise AttributeError(f"Atom is immutable (tried to set {name!r})")

    def __getnewargs__(self) -> tuple[str, ...]:  # type: ignore[override]  # pickling calls __new__(pred, *args)
        return (self.pred, *self.args)

    def __repr__(self) -> str:
        return f"Atom({', '.join(repr(p) for p in (self.pred, *self.args))})"


@functools.lru_cache(maxsize=1 << 16)
def _parse(text: str) -> Atom:
    """One parse per distinct text (states repeat the same atoms over and over)."""
    parts = text.strip().removeprefix("(").removesuffix(")").split()
    if not parts:
        raise ValueError(f"not an atom: {text!r} (valid: '(pred arg ...)')")
    return Atom(parts[0], *parts[1:])


def atom_objects(atoms: Iterable[str]) -> tuple[str, ...]:
    """The objects the ``atoms`` name, in order of first mention; an atom may carry a ``+``/``-``
    sign (as in :func:`kinotamp.world.abstraction.disagreement`)."""
    out: list[str] = []
    for a in atoms:
        for name in Atom.parse(a.lstrip("+-")).args:
            if name not in out:
                out.append(name)
    return tuple(out)
