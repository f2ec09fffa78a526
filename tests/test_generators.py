from __future__ import annotations

import pytest

from kinotamp.domains import DOMAINS, get_domain
from kinotamp.domains.blocksworld.generator import COLOURS
from kinotamp.domains.blocksworld.generator import generate as bw_generate
from kinotamp.domains.kitchen.generator import FOODS
from kinotamp.domains.kitchen.generator import generate as kitchen_generate
from kinotamp.errors import DomainError
from kinotamp.symbolic.pddl import load_task


@pytest.mark.parametrize("n", range(2, 11))
@pytest.mark.parametrize("seed", range(6))
def test_blocksworld_instances(n, seed):
    inst = bw_generate(n, seed)
    assert len(inst.blocks) == n == len(set(inst.blocks)) and set(inst.blocks) <= set(COLOURS)
    assert 2 <= len(inst.init) <= 3 and all(inst.init)
    assert sorted(b for s in inst.init for b in s) == sorted(inst.blocks)
    assert sorted(b for s in inst.goal for b in s) == sorted(inst.blocks)
    assert frozenset(inst.goal) != frozenset(inst.init)


def test_blocksworld_varies_with_seed():
    assert len({bw_generate(6, s).to_pddl() for s in range(10)}) == 10


@pytest.mark.parametrize("n", range(1, 7))
def test_kitchen_instances(n, tmp_path):
    inst = kitchen_generate(n, 3)
    assert inst.foods == FOODS and len(set(inst.goal)) == n and set(inst.goal) <= set(FOODS)
    task = load_task(*DOMAINS["kitchen"].write(n, 3, tmp_path))
    assert task.goal_pos == {f"(cooked {f})" for f in inst.goal}
    assert {f"(on {f} mytable)" for f in FOODS} <= task.init


@pytest.mark.parametrize("domain", sorted(DOMAINS))
def test_same_seed_byte_identical_files(domain, tmp_path):
    a = DOMAINS[domain].write(5, 42, tmp_path / "a")
    b = DOMAINS[domain].write(5, 42, tmp_path / "b")
    for x, y in zip(a, b):
        assert x.read_bytes() == y.read_bytes()


def test_bad_generator_arguments():
    with pytest.raises(DomainError, match=r"blocksworld needs n between 2 and 16 blocks, got n=1"):
        bw_generate(1, 0)
    with pytest.raises(DomainError, match=r"kitchen needs n between 1 and 6 foods to cook, got n=7"):
        kitchen_generate(7, 0)
    with pytest.raises(DomainError, match=r"unknown domain 'towers'; available domains: blocksworld, kitchen"):
        get_domain("towers")
