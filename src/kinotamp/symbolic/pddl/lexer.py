"""The PDDL lexer: a file's text read into tokens and then into one nested list (an
s-expression) whose every symbol and list carries its line and column, so that every later error
names where it is.

Symbols are lower-cased here (PDDL is case-insensitive); comments (``;`` to the end of the line)
are dropped; nesting deeper than :data:`MAX_DEPTH` is refused.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

from kinotamp.errors import PDDLError

__all__ = ["MAX_DEPTH", "Sym", "SList", "Expr", "Source", "read_sexpr", "expect_list", "expect_sym"]

# Lists nested deeper than this are refused: no PDDL of the supported fragment comes near it, and
# the formula reader (which recurses into 'and') must stay far below Python's recursion limit.
MAX_DEPTH = 100


@dataclass(frozen=True, slots=True)
class Sym:
    """A symbol token with its position."""

    text: str
    line: int
    col: int


@dataclass(frozen=True, slots=True)
class SList:
    """A parenthesised list with the position of its opening parenthesis."""

    items: tuple[Sym | SList, ...]
    line: int
    col: int


Expr = Sym | SList


class Source:
    """The text of one PDDL file and the helpers that report errors in it."""

    def __init__(self, text: str, name: str) -> None:
        self.text = text
        self.name = name

    def error(self, message: str, at: Expr | None = None) -> PDDLError:
        """A :class:`PDDLError` in this file, at ``at``'s line and column where given."""
        if at is None:
            return PDDLError(message, self.name)
        return PDDLError(message, self.name, at.line, at.col)

    @classmethod
    def from_file(cls, path: str | Path) -> Source:
        """The file at ``path``; a missing, unreadable or non-text file is a :class:`PDDLError`."""
        path = Path(path)
        try:
            raw = path.read_bytes()
        except FileNotFoundError:
            raise PDDLError("file not found", path) from None
        except IsADirectoryError:
            raise PDDLError("is a directory, expected a PDDL file", path) from None
        except OSError as exc:
            raise PDDLError(f"cannot read file: {exc.strerror}", path) from None
        return cls.from_bytes(raw, str(path))

    @classmethod
    def from_bytes(cls, raw: bytes, name: str) -> Source:
        """``raw`` as UTF-8 PDDL text named ``name``; binary or non-UTF-8 bytes are a :class:`PDDLError`."""
        if b"\x00" in raw:
            raise PDDLError("binary file, expected PDDL text", name)
        try:
            text = raw.decode("utf-8")
        except UnicodeDecodeError as exc:
            line = raw[: exc.start].count(b"\n") + 1
            raise PDDLError(
                f"not UTF-8 text (byte 0x{raw[exc.start]:02x}), expected PDDL text", name, line
            ) from None
        return cls(text, name)


def _tokens(src: Source) -> Iterator[tuple[str, int, int]]:
    """(token, line, column) of every parenthesis and symbol of ``src``, comments left out."""
    text = src.text
    i, n, line, col = 0, len(text), 1, 1
    while i < n:
        ch = text[i]
        if ch == "\n":
            i, line, col = i + 1, line + 1, 1
        elif ch.isspace():
            i, col = i + 1, col + 1
        elif ch == ";":
            while i < n and text[i] != "\n":
                i += 1
        elif ch in "()":
            yield ch, line, col
            i, col = i + 1, col + 1
        else:
            j = i
            while j < n and not text[j].isspace() and text[j] not in "();":
                j += 1
            yield text[i:j], line, col
            col += j - i
            i = j


def read_sexpr(src: Source) -> SList:
    """The single top-level list of a file."""
    stack: list[tuple[list[Expr], int, int]] = []
    top: list[SList] = []
    for tok, line, col in _tokens(src):
        if tok == "(":
            if len(stack) >= MAX_DEPTH:
                raise PDDLError(f"parentheses nested more than {MAX_DEPTH} deep", src.name, line, col)
            stack.append(([], line, col))
        elif tok == ")":
            if not stack:
                raise PDDLError("unbalanced parentheses: ')' without a matching '('", src.name, line, col)
            items, l0, c0 = stack.pop()
            node = SList(tuple(items), l0, c0)
            if stack:
                stack[-1][0].append(node)
            else:
                top.append(node)
        else:
            if not stack:
                raise PDDLError(
                    f"unexpected '{tok}' outside parentheses, expected '(define'", src.name, line, col
                )
            stack[-1][0].append(Sym(tok.lower(), line, col))
    if stack:
        _, line, col = stack[-1]
        raise PDDLError("unbalanced parentheses: '(' is never closed", src.name, line, col)
    if not top:
        raise PDDLError(
            "empty file, expected '(define (domain ...) ...)' or '(define (problem ...) ...)'", src.name, 1, 1
        )
    if len(top) > 1:
        extra = top[1]
        raise PDDLError(
            "more than one top-level expression, expected a single '(define ...)'",
            src.name,
            extra.line,
            extra.col,
        )
    return top[0]


def expect_list(src: Source, e: Expr, what: str) -> SList:
    """``e`` where it is a parenthesised list, else an error that it should be ``what``."""
    if not isinstance(e, SList):
        raise src.error(f"expected {what} in parentheses, found '{e.text}'", e)
    return e


def expect_sym(src: Source, e: Expr, what: str) -> Sym:
    """``e`` where it is a symbol, else an error that it should be ``what``."""
    if not isinstance(e, Sym):
        raise src.error(f"expected {what}, found a parenthesised list", e)
    return e
