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
    with pytest.raises(DomainError, match=r"blocksworld needs n between 2 and 24 blocks, got n=1"):
        bw_generate(1, 0)
    # the limit says why
    with pytest.raises(
        DomainError, match=r"got n=25 \(at most 24: the colours .* 6 towers of 4 .* reaches holds\)"
    ):
        bw_generate(25, 0)
    with pytest.raises(DomainError, match=r"kitchen needs n between 1 and 6 foods to cook, got n=7"):
        kitchen_generate(7, 0)
    with pytest.raises(
        DomainError, match=r"unknown domain 'towers'; available domains: blocksworld, kitchen"
    ):
        get_domain("towers")


def test_large_blocksworld_instances_keep_to_low_towers_and_lay_out_in_reach():
    from kinotamp.domains.blocksworld import scene as bs
    from kinotamp.domains.blocksworld.generator import COLOURS

    for n in (14, 20, 24):
        for seed in range(4):
            inst = bw_generate(n, seed)
            assert all(len(s) <= 4 for s in inst.init + inst.goal)
            assert len(inst.init) <= 6 and len(inst.goal) <= 6
            assert len(set(inst.blocks)) == n and set(inst.blocks) <= set(COLOURS)
            scene = bs.build_scene(inst)
            spots = {(round(o.pos[0], 6), round(o.pos[1], 6)) for o in scene.objects}
            assert len(spots) == len(inst.init)
            assert all(bs.reachable(x, y, large=True) for x, y in spots)
    # up to 12 blocks the instances are those of before (six-block towers allowed, 16 colours)
    assert any(len(s) > 4 for seed in range(20) for s in bw_generate(12, seed).init)
    assert all(set(bw_generate(16, seed).blocks) <= set(COLOURS[:16]) for seed in range(5))
