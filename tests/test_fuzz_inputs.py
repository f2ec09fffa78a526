"""Property tests: random and mutated inputs to the three readers (PDDL, scene, configuration).

Whatever the input, a reader either returns or raises one of the project's own errors (a
:class:`KinoTampError`); anything else (a ``ValueError``, ``KeyError``, ``RecursionError`` ...)
is a bug. The mutations start from the real thing: the shipped domain and problem texts, a scene
laid out by the registry, a valid configuration.
"""

from __future__ import annotations

import copy
import json
import math
import re

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from kinotamp.config import PlannerConfig
from kinotamp.domains import DOMAINS
from kinotamp.domains.registry import build_scene_for
from kinotamp.errors import ConfigError, PDDLError, SceneError
from kinotamp.symbolic.pddl import ground, parse_domain, parse_problem
from kinotamp.world.scene import Scene, load_scene

FUZZ = settings(
    max_examples=150, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow]
)

# -- PDDL ---------------------------------------------------------------------------------------


def _small(d: str) -> int:
    """A small size the domain's generator accepts (2, or its smallest)."""
    return max(2, (DOMAINS[d].binding.n_range or (2, 2))[0])


TEXTS = {d: (DOMAINS[d].domain_text(), DOMAINS[d].generate(_small(d), 0).to_pddl()) for d in sorted(DOMAINS)}
DOMAIN_OBJECTS = {d: parse_domain(text=TEXTS[d][0]) for d in TEXTS}
# Tokens that make a parser's corner cases: empty lists, connectives, typing, equality, odd text.
EXTRA_TOKENS = [
    "(",
    ")",
    "()",
    "(not ())",
    "(and)",
    "(not)",
    "not",
    "and",
    "or",
    "=",
    "-",
    "?x",
    "?",
    ":init",
    ":goal",
    ":action",
    ":parameters",
    ":effect",
    ":types",
    "either",
    "object",
    "define",
    "0",
    "-1",
    "é",
    "\u00a0",
    ";",
    '"',
    "(:init ())",
    "(= ?x ?x)",
    "(- a)",
    "((",
    "))",
]


def _tokens(text: str) -> list[str]:
    return re.findall(r"[()]|[^\s()]+", re.sub(r";[^\n]*", "", text))


# (kind, i, j): delete token i, duplicate it, swap it with token j, put an extra token at i, or
# empty the list that starts at the i-th '(' (its items removed) or drop its parentheses
KINDS = ["delete", "duplicate", "swap", "insert", "replace", "empty", "unwrap"]
mutation = st.tuples(st.sampled_from(KINDS), st.integers(0, 10_000), st.integers(0, 10_000))


def _close(toks: list[str], i: int) -> int | None:
    """The index of the ')' that closes the '(' at ``i``."""
    depth = 0
    for k in range(i, len(toks)):
        depth += {"(": 1, ")": -1}.get(toks[k], 0)
        if depth == 0:
            return k
    return None


def _mutate(tokens: list[str], edits: list[tuple[str, int, int]]) -> str:
    toks = list(tokens)
    for kind, i, j in edits:
        if not toks:
            break
        i %= len(toks)
        if kind in ("empty", "unwrap"):
            opens = [k for k, t in enumerate(toks) if t == "("]
            if not opens:
                continue
            start = opens[i % len(opens)]
            end = _close(toks, start)
            if end is None:
                continue
            toks[start : end + 1] = ["(", ")"] if kind == "empty" else toks[start + 1 : end]
        elif kind == "delete":
            del toks[i]
        elif kind == "duplicate":
            toks.insert(i, toks[i])
        elif kind == "swap":
            j %= len(toks)
            toks[i], toks[j] = toks[j], toks[i]
        else:
            extra = EXTRA_TOKENS[j % len(EXTRA_TOKENS)]
            if kind == "insert":
                toks.insert(i, extra)
            else:
                toks[i] = extra
    return " ".join(toks)


def _read_pddl(domain_text: str, problem_text: str | None, domain=None) -> None:
    """Parse (and ground, when both parse); only PDDLError may come out."""
    try:
        dom = domain if domain is not None else parse_domain(text=domain_text, name="d.pddl")
        if problem_text is not None:
            prob = parse_problem(dom, text=problem_text, name="p.pddl")
            ground(dom, prob)
    except PDDLError as exc:
        assert str(exc).startswith(("d.pddl", "p.pddl", "<domain>", "<problem>")), str(exc)


@pytest.mark.parametrize("domain", sorted(TEXTS))
@FUZZ
@given(edits=st.lists(mutation, min_size=1, max_size=4))
def test_mutated_domains_give_only_pddl_errors(domain, edits):
    dom_text, prob_text = TEXTS[domain]
    _read_pddl(_mutate(_tokens(dom_text), edits), prob_text)


@pytest.mark.parametrize("domain", sorted(TEXTS))
@FUZZ
@given(edits=st.lists(mutation, min_size=1, max_size=4))
def test_mutated_problems_give_only_pddl_errors(domain, edits):
    _, prob_text = TEXTS[domain]
    _read_pddl("", _mutate(_tokens(prob_text), edits), domain=DOMAIN_OBJECTS[domain])


@pytest.mark.parametrize("domain", sorted(TEXTS))
def test_every_single_edit_of_the_shipped_texts_gives_only_pddl_errors(domain):
    # Exhaustive where hypothesis samples: each token deleted or duplicated, each list emptied or
    # unwrapped, in the domain and in the problem; and each odd token put before each problem token.
    dom_text, prob_text = TEXTS[domain]
    for kind in ("delete", "duplicate", "empty", "unwrap"):
        toks = _tokens(dom_text)
        for i in range(len(toks) if kind in ("delete", "duplicate") else toks.count("(")):
            _read_pddl(_mutate(toks, [(kind, i, 0)]), prob_text)
    toks = _tokens(prob_text)
    for kind in ("delete", "duplicate", "empty", "unwrap"):
        for i in range(len(toks) if kind in ("delete", "duplicate") else toks.count("(")):
            _read_pddl("", _mutate(toks, [(kind, i, 0)]), domain=DOMAIN_OBJECTS[domain])
    for i in range(len(toks)):
        for j in range(len(EXTRA_TOKENS)):
            _read_pddl("", _mutate(toks, [("insert", i, j)]), domain=DOMAIN_OBJECTS[domain])


@FUZZ
@given(text=st.text(alphabet="()?-:=; \nabdefinorstx\u00e9", max_size=120))
def test_random_text_gives_only_pddl_errors(text):
    _read_pddl(text, None)
    _read_pddl("", text, domain=DOMAIN_OBJECTS["blocksworld"])


def test_the_crashes_the_fuzzing_found_are_pddl_errors():
    dom = DOMAIN_OBJECTS["blocksworld"]
    head = "(define (problem p) (:domain blocksworld-original) (:objects a b)"
    with pytest.raises(PDDLError, match=r"^p:1:\d+: empty atom '\(\)' in :init, expected"):
        parse_problem(dom, text=head + " (:init ()) (:goal (clear a)))", name="p")
    with pytest.raises(PDDLError, match=r"^p:1:\d+: 'not' of an empty list in :goal, expected"):
        parse_problem(dom, text=head + " (:init) (:goal (not ())))", name="p")
    with pytest.raises(PDDLError, match=r"^p:1:\d+: empty atom '\(\)' inside 'and' in :goal, expected"):
        parse_problem(dom, text=head + " (:init (clear a)) (:goal (and (clear a) ())))", name="p")
    for empty in ("()", "(and)", "(and (and))"):
        with pytest.raises(PDDLError, match=r"^p:1:\d+: the :goal is empty, expected at least one literal"):
            parse_problem(dom, text=head + f" (:init (clear a)) (:goal {empty}))", name="p")
    with pytest.raises(PDDLError, match=r"^d:1:\d+: empty atom '\(\)' inside 'and' in"):
        parse_domain(text="(define (domain d) (:predicates (p)) (:action a :effect (and (p) ())))", name="d")
    deep = "(define (domain d) (:predicates (p)) (:action a :precondition " + "(and " * 3000 + ")" * 3002
    with pytest.raises(PDDLError, match=r"nested more than \d+ deep"):
        parse_domain(text=deep, name="d")


# -- scenes -------------------------------------------------------------------------------------

SCENES = {d: build_scene_for(d, DOMAINS[d].generate(_small(d), 0)).to_dict() for d in sorted(DOMAINS)}
ODD_VALUES = [
    None,
    True,
    False,
    0,
    -1,
    1e308,
    -1e308,
    math.nan,
    math.inf,
    -math.inf,
    "x",
    "",
    [],
    {},
    [1, 2],
    [math.nan] * 3,
    ["a", "b", "c"],
    {"name": "x"},
    1e-12,
    2,
    "pr2",
    [0.0, 0.0, 0.0, 0.0],
]


def _paths(node, prefix=()):
    """Every path (keys and indexes) into a JSON document."""
    yield prefix
    if isinstance(node, dict):
        for k, v in node.items():
            yield from _paths(v, (*prefix, k))
    elif isinstance(node, list):
        for i, v in enumerate(node):
            yield from _paths(v, (*prefix, i))


scene_edit = st.tuples(
    st.sampled_from(["delete", "set", "set", "nan", "scale", "negate"]),
    st.integers(0, 10_000),
    st.integers(0, 10_000),
)


def _edit_scene(doc: dict, edits) -> dict:
    doc = copy.deepcopy(doc)
    for kind, i, j in edits:
        paths = [p for p in _paths(doc) if p]
        if not paths:
            break
        path = paths[i % len(paths)]
        parent = doc
        for key in path[:-1]:
            parent = parent[key]
        key = path[-1]
        if kind == "delete":
            del parent[key]
        elif kind == "set":
            parent[key] = copy.deepcopy(ODD_VALUES[j % len(ODD_VALUES)])
        elif kind == "nan":
            parent[key] = math.nan
        elif isinstance(parent[key], (int, float)) and not isinstance(parent[key], bool):
            parent[key] = -parent[key] if kind == "negate" else parent[key] * (10.0 ** ((j % 13) - 6))
    return doc


def _read_scene(doc) -> None:
    try:
        Scene.from_dict(doc, source="s.json")
    except SceneError as exc:
        assert str(exc).startswith("s.json"), str(exc)


@pytest.mark.parametrize("domain", sorted(SCENES))
@FUZZ
@given(edits=st.lists(scene_edit, min_size=1, max_size=3))
def test_mutated_scenes_give_only_scene_errors(domain, edits):
    _read_scene(_edit_scene(SCENES[domain], edits))


@pytest.mark.slow
@pytest.mark.parametrize("domain", sorted(SCENES))
def test_every_single_field_edit_of_a_real_scene_gives_only_scene_errors(domain):
    # Exhaustive: each field (at any depth) deleted or set to each odd value.
    doc = SCENES[domain]
    paths = [p for p in _paths(doc) if p]
    for i in range(len(paths)):
        _read_scene(_edit_scene(doc, [("delete", i, 0)]))
        for j in range(len(ODD_VALUES)):
            _read_scene(_edit_scene(doc, [("set", i, j)]))


json_values = st.recursive(
    st.none() | st.booleans() | st.integers() | st.floats() | st.text(max_size=5),
    lambda kids: st.lists(kids, max_size=4) | st.dictionaries(st.text(max_size=8), kids, max_size=4),
    max_leaves=12,
)


@pytest.mark.slow
@FUZZ
@given(doc=json_values)
def test_random_json_documents_give_only_scene_errors(doc):
    _read_scene(doc)


@FUZZ
@given(edits=st.lists(scene_edit, min_size=1, max_size=2), cut=st.integers(0, 10_000))
def test_scene_files_cut_or_edited_give_only_scene_errors(tmp_path_factory, edits, cut):
    text = json.dumps(_edit_scene(SCENES["kitchen"], edits))
    f = tmp_path_factory.mktemp("scene") / "scene.json"
    f.write_text(text[: cut % (len(text) + 1)])
    try:
        load_scene(f)
    except SceneError as exc:
        assert str(exc).startswith(str(f)), str(exc)


def test_the_scene_crashes_the_fuzzing_found_are_scene_errors(tmp_path):
    doc = SCENES["kitchen"]
    for path, value, pattern in [
        (("objects", 0, "mass"), math.nan, r"objects\[0\]\.mass: expected a finite number"),
        (("objects", 0, "name"), 5, r"objects\[0\]\.name: expected a string"),
        (("regions", 0, "height"), "tall", r"regions\[0\]\.height: expected a number"),
        (("regions", 0, "size"), [0, 0.2], r"regions\[0\]\.size: must be positive"),
        (("cameras", 0, "fovy"), math.inf, r"cameras\[0\]\.fovy: expected a finite number"),
        (("objects", 0, "rgba"), [2, 0, 0, 1], r"objects\[0\]\.rgba: each value must be from 0 to 1"),
        (("objects", 0, "size"), [True, 0.04, 0.04], r"objects\[0\]\.size: expected numbers"),
        (("version",), True, r"version: True is not supported"),
    ]:
        bad = copy.deepcopy(doc)
        node = bad
        for key in path[:-1]:
            node = node[key]
        node[path[-1]] = value
        with pytest.raises(SceneError, match="^s.json: " + pattern):
            Scene.from_dict(bad, source="s.json")
    f = tmp_path / "deep.json"
    f.write_text("[" * 100_000 + "]" * 100_000)
    with pytest.raises(SceneError, match="nested too deeply"):
        load_scene(f)


# -- configuration ------------------------------------------------------------------------------

KEYS = [
    "k",
    "topk_timeout",
    "retries",
    "timeout",
    "workers",
    "seed",
    "guide",
    "expansion",
    "lazy_batch",
    "lazy_patience",
    "motion",
    "vlm",
    "timeout",
    "model",
    "image_width",
    "speed",
    "goal_samples",
    "ik_restarts",
    "nope",
]
toml_values = st.recursive(
    st.booleans() | st.integers(-3, 10**6) | st.floats() | st.sampled_from(["", "bfs", "lazy", "x"]),
    lambda kids: st.lists(kids, max_size=3) | st.dictionaries(st.sampled_from(KEYS), kids, max_size=4),
    max_leaves=10,
)


@FUZZ
@given(data=st.dictionaries(st.sampled_from(KEYS), toml_values, max_size=5))
def test_random_configurations_give_only_config_errors(data):
    try:
        cfg = PlannerConfig.from_mapping(data, "c.toml")
    except ConfigError as exc:
        assert str(exc).startswith("c.toml: ") and "\n" not in str(exc), str(exc)
    else:
        assert isinstance(cfg, PlannerConfig)


GOOD_TOML = 'k = 5\nseed = 2\nguide = "bfs"\n[motion]\ngoal_samples = 4\nspeed = 0.5\n[vlm]\ntimeout = 3.5\n'
TOML_BITS = ['"', "=", "[", "]", "\n", "x", "-", "0", ".", "nan", ""]


@FUZZ
@given(edits=st.lists(st.tuples(st.integers(0, 10_000), st.sampled_from(TOML_BITS)), min_size=1, max_size=4))
def test_edited_toml_files_give_only_config_errors(tmp_path_factory, edits):
    text = GOOD_TOML
    for i, s in edits:
        i %= len(text) + 1
        text = text[:i] + s + text[i + 1 :]
    f = tmp_path_factory.mktemp("cfg") / "p.toml"
    f.write_text(text)
    try:
        PlannerConfig.from_toml(f)
    except ConfigError as exc:
        assert str(exc).startswith(str(f)), str(exc)
