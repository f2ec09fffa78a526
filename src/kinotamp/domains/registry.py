"""The shipped domains by name: their PDDL text and their seeded instance generators."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Protocol

from kinotamp.domains.blocksworld import generator as _bw
from kinotamp.domains.kitchen import generator as _kitchen
from kinotamp.errors import DomainError

__all__ = ["Instance", "DomainSpec", "DOMAINS", "get_domain"]


class Instance(Protocol):
    n: int
    seed: int

    @property
    def name(self) -> str: ...

    def to_pddl(self) -> str: ...


@dataclass(frozen=True, slots=True)
class DomainSpec:
    name: str
    package: str
    generator: Callable[[int, int], Instance]
    summary: str

    def domain_text(self) -> str:
        return resources.files(self.package).joinpath("domain.pddl").read_text(encoding="utf-8")

    def generate(self, n: int, seed: int) -> Instance:
        return self.generator(n, seed)

    def write(self, n: int, seed: int, out: str | Path) -> tuple[Path, Path]:
        """Write ``out/domain.pddl`` and ``out/problem.pddl``; returns their paths."""
        inst = self.generate(n, seed)
        out = Path(out)
        out.mkdir(parents=True, exist_ok=True)
        dom, prob = out / "domain.pddl", out / "problem.pddl"
        _write_atomic(dom, self.domain_text())
        _write_atomic(prob, inst.to_pddl())
        return dom, prob


def _write_atomic(path: Path, text: str) -> None:
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_text(text, encoding="utf-8")
    tmp.replace(path)


DOMAINS: dict[str, DomainSpec] = {
    "blocksworld": DomainSpec(
        "blocksworld",
        "kinotamp.domains.blocksworld",
        _bw.generate,
        "n coloured blocks in 2-3 stacks, restack them into a new order (PR2 left arm)",
    ),
    "kitchen": DomainSpec(
        "kitchen",
        "kinotamp.domains.kitchen",
        _kitchen.generate,
        "clean n foods on the sink, then cook them on the stove (KUKA iiwa)",
    ),
}


def get_domain(name: str) -> DomainSpec:
    try:
        return DOMAINS[name]
    except KeyError:
        raise DomainError(f"unknown domain '{name}'; shipped domains: {', '.join(DOMAINS)}") from None
