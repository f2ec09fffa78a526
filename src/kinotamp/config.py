"""The planner's configuration: frozen dataclasses, one per stage, composed into one, loadable
from TOML and passed in explicitly (there is no global settings object).

Every value is checked against its field's annotated type (a whole number must be an integer and
not ``true``/``false``; a number may be written as an integer; ``str | None`` is a string) and
range, whether the configuration is built in Python or read from a file. A refusal is a
:class:`ConfigError` with one line that names the file, the dotted field (``vlm.timeout``), the
bad value and what would be valid. :class:`MotionConfig`'s fields are
found by introspection, so new ones are checked without a change here: a whole number must be at
least 1 (0 or more for ``*_restarts``, a count of further tries), a real number positive and
finite.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import numbers
import os
import tomllib
import types
import typing
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path

from kinotamp.errors import ConfigError

__all__ = [
    "ConfigError",
    "GUIDES",
    "GUIDE_ENTRY_POINTS",
    "guide_names",
    "EXPANSIONS",
    "OPENAI_BASE_URL",
    "PAPER_MODEL",
    "MotionConfig",
    "VLMConfig",
    "PlannerConfig",
]

GUIDES = ("heuristic", "bfs", "vlm")
EXPANSIONS = ("auto", "all", "lazy")
OPENAI_BASE_URL = "https://api.openai.com/v1"  # the official endpoint
PAPER_MODEL = "gpt-4o"  # the model the paper used


# --------------------------------------------------------------------------------------------
# Checking one value


@dataclass(frozen=True, slots=True)
class _Range:
    """A condition on a value of the right type and how to say it ("at least 1")."""

    test: Callable[[typing.Any], bool]  # called with a value of the field's type
    text: str


def _at_least(n: int, text: str | None = None) -> _Range:
    return _Range(lambda v: v >= n, text or (f"at least {n}" if n else "0 or more"))


_POSITIVE = _Range(lambda v: math.isfinite(v) and v > 0, "greater than 0 and finite")


GUIDE_ENTRY_POINTS = "kinotamp.guides"


def guide_names() -> tuple[str, ...]:
    """The shipped guides, then those installed packages add (entry point group kinotamp.guides)."""
    from importlib.metadata import entry_points

    extra = sorted({ep.name for ep in entry_points(group=GUIDE_ENTRY_POINTS)} - set(GUIDES))
    return (*GUIDES, *extra)


def _one_of(choices: tuple[str, ...]) -> _Range:
    return _Range(lambda v: v in choices, f"one of {', '.join(choices)}")


# Ranges by field; a field not named has only its type checked (MotionConfig's come from _motion_range).
_PLANNER_RANGES: dict[str, _Range] = {
    "k": _at_least(1),
    "topk_timeout": _POSITIVE,
    "topk_wait": _POSITIVE,
    "retries": _at_least(0),
    "max_backtracks": _at_least(1),
    "max_revisits": _at_least(0),
    "max_state_nodes": _at_least(0, "0 (no limit) or more"),
    "timeout": _POSITIVE,
    "workers": _at_least(0, "0 (one per core) or more"),
    "seed": _at_least(0),
    "guide": _Range(
        lambda v: v in guide_names(),
        f"one of {', '.join(GUIDES)} or an installed guide (entry point group {GUIDE_ENTRY_POINTS})",
    ),
    "expansion": _one_of(EXPANSIONS),
    "lazy_batch": _at_least(0, "0 (a whole distance level) or more"),
    "lazy_patience": _at_least(1),
    "replans": _at_least(0, "0 (never replan) or more"),
    "replan_timeout": _POSITIVE,
}
_VLM_RANGES: dict[str, _Range] = {
    "timeout": _POSITIVE,
    "retries": _at_least(0),
    "image_width": _at_least(1),
    "image_height": _at_least(1),
    "temperature": _Range(lambda v: math.isfinite(v) and 0 <= v <= 2, "from 0 to 2"),
}


def _motion_range(name: str, hint: object) -> _Range | None:
    if hint is int:
        return _at_least(0) if name.endswith("_restarts") or name == "robust" else _at_least(1)
    if hint is float:
        return _POSITIVE
    return None


def _is_int(v: object) -> bool:
    return isinstance(v, numbers.Integral) and not isinstance(v, bool)


def _is_real(v: object) -> bool:
    return isinstance(v, numbers.Real) and not isinstance(v, bool)


def _kind(v: object) -> str:
    """How a value reads to a person who wrote a TOML file."""
    if isinstance(v, bool):
        return "true or false"
    if _is_int(v):
        return "a whole number"
    if _is_real(v):
        return "a number"
    if isinstance(v, str):
        return "a string"
    if isinstance(v, Mapping):
        return "a table"
    if isinstance(v, (list, tuple)):
        return "a list"
    return type(v).__name__


def _show(v: object) -> str:
    if isinstance(v, Mapping):
        return "a table"
    if isinstance(v, bool):
        return "true" if v else "false"
    text = repr(v)
    return text if len(text) <= 60 else text[:57] + "..."


def _type_text(hint: object) -> str | None:
    """What a value of ``hint`` is called, or None for a type this module does not check."""
    if hint is bool:
        return "true or false"
    if hint is int:
        return "a whole number"
    if hint is float:
        return "a number"
    if hint is str:
        return "a string"
    if isinstance(hint, types.UnionType) or typing.get_origin(hint) is typing.Union:
        args = [a for a in typing.get_args(hint) if a is not type(None)]
        if len(args) == 1:
            return _type_text(args[0])
    return None


def _has_type(v: object, hint: object) -> bool:
    if hint is bool:
        return isinstance(v, bool)
    if hint is int:
        return _is_int(v)
    if hint is float:
        return _is_real(v)
    if hint is str:
        return isinstance(v, str)
    if isinstance(hint, types.UnionType) or typing.get_origin(hint) is typing.Union:
        return any(v is None if a is type(None) else _has_type(v, a) for a in typing.get_args(hint))
    return True  # not a type this module knows: the dataclass itself decides


def _check_value(name: str, v: object, hint: object, rng: _Range | None) -> str | None:
    """Why ``v`` is not a valid value of the field ``name`` (a dotted path), or None if it is."""
    if not _has_type(v, hint):
        expected = _type_text(hint) or getattr(hint, "__name__", str(hint))
        extra = f" ({rng.text})" if rng is not None else ""
        got = _show(v) if isinstance(v, Mapping) else f"{_show(v)} ({_kind(v)})"
        return f"{name} must be {expected}{extra}, got {got}"
    if rng is not None and v is not None and not rng.test(v):
        return f"{name} must be {rng.text}, got {_show(v)}"
    return None


@functools.cache
def _hints(klass: type) -> dict[str, object]:
    return typing.get_type_hints(klass)


def _ranges(klass: type) -> dict[str, _Range | None]:
    hints = _hints(klass)
    if klass is PlannerConfig:
        return {f.name: _PLANNER_RANGES.get(f.name) for f in dataclasses.fields(klass)}
    if klass is VLMConfig:
        return {f.name: _VLM_RANGES.get(f.name) for f in dataclasses.fields(klass)}
    return {f.name: _motion_range(f.name, hints[f.name]) for f in dataclasses.fields(klass)}


def _validate(obj: object, prefix: str) -> None:
    """Check every field of a constructed config; the message names ``prefix + field``."""
    klass: type = type(obj)
    hints = _hints(klass)
    for name, rng in _ranges(klass).items():
        why = _check_value(prefix + name, getattr(obj, name), hints[name], rng)
        if why:
            raise ConfigError(why)


# --------------------------------------------------------------------------------------------
# The configurations


@dataclass(frozen=True, slots=True)
class VLMConfig:
    """An OpenAI-compatible chat-completions endpoint.

    Unset values come from the environment, the project's own variables first:
    ``KINOTAMP_VLM_BASE_URL`` then ``OPENAI_BASE_URL``, ``KINOTAMP_VLM_API_KEY`` then
    ``OPENAI_API_KEY``, and ``KINOTAMP_VLM_MODEL``. With no base URL anywhere but an API key,
    :meth:`resolved` picks the official endpoint (:data:`OPENAI_BASE_URL`) and, unless a model is
    named, the paper's model :data:`PAPER_MODEL`; with neither a base URL nor a key there is no
    endpoint (``base_url`` stays ``None``), so nothing is ever sent without being asked for."""

    base_url: str | None = None
    model: str | None = None
    api_key: str | None = None
    timeout: float = 60.0  # s per request
    retries: int = 2  # further tries after a failed or malformed answer
    cache_dir: str | None = None  # requests and answers by content hash; None: no cache
    replay_only: bool = False  # answer only from the cache, never call the endpoint
    image_width: int = 320
    image_height: int = 240
    temperature: float = 0.0

    def __post_init__(self) -> None:
        _validate(self, "vlm.")

    def resolved(self) -> VLMConfig:
        """This configuration with the endpoint, model and key filled in from the environment where unset."""
        env = os.environ
        base_url = self.base_url or env.get("KINOTAMP_VLM_BASE_URL") or env.get("OPENAI_BASE_URL") or None
        model = self.model or env.get("KINOTAMP_VLM_MODEL") or None
        api_key = self.api_key or env.get("KINOTAMP_VLM_API_KEY") or env.get("OPENAI_API_KEY") or None
        if base_url is None and api_key is not None:
            base_url = OPENAI_BASE_URL
        if model is None and base_url is not None and base_url.rstrip("/") == OPENAI_BASE_URL:
            model = PAPER_MODEL
        return dataclasses.replace(self, base_url=base_url, model=model, api_key=api_key)

    @property
    def has_endpoint(self) -> bool:
        """Whether a model can be asked (after :meth:`resolved`): a base URL and a model, and an
        API key where the base URL is the official endpoint (which refuses requests without one)."""
        official = self.base_url is not None and self.base_url.rstrip("/") == OPENAI_BASE_URL
        return bool(self.base_url and self.model) and (bool(self.api_key) or not official)


@dataclass(frozen=True, slots=True)
class MotionConfig:
    """The motion layer's settings: goal samples, IK and RRT-Connect budgets, speeds and timings
    (read by :class:`kinotamp.motion.refine.Refiner`)."""

    goal_samples: int = 12  # grasp or placement poses tried per refinement
    rrt_goals: int = 3  # collision-free goal configurations handed to RRT-Connect before giving up
    ik_restarts: int = 3
    ik_collision_restarts: int = 3  # fresh IK postures tried when a goal configuration collides
    rrt_checks: int = 20000  # collision checks per RRT-Connect call
    retreat: float = 0.06  # pre-grasp / pre-place distance, m
    spot_samples: int = 128  # placement spots drawn (and checked for room) per refinement
    speed: float = 0.8  # fraction of the joint limits for free and carrying motion
    slow: float = 0.3  # fraction for the short approach, descent, lift and retreat
    close_time: float = 0.3  # s for the fingers to close (or open) with the arm still
    settle_time: float = 0.15  # s to let the scene settle after a primitive
    control_dt: float = 0.004  # s between trajectory samples (two physics steps)
    # a carrying motion may use 1/carry_safety of what the grasp can hold (kinotamp.motion.carry)
    carry_safety: float = 25.0
    # robust refinement (kinotamp.search.robust): a consistent refinement is also executed under
    # this many perturbations of robust_perturb (a preset or KEY=VALUE list, as replay --perturb)
    # and kept only if every one succeeds; 0: not at all (the spec is read when the search starts)
    robust: int = 0
    robust_perturb: str = "hard"

    def __post_init__(self) -> None:
        if not self.carry_safety >= 1:
            raise ValueError(f"MotionConfig.carry_safety must be at least 1, got {self.carry_safety}")
        for f in ("goal_samples", "rrt_goals"):
            if getattr(self, f) < 1:
                raise ValueError(f"MotionConfig.{f} must be at least 1, got {getattr(self, f)}")
        for f in ("speed", "slow"):
            if not 0 < getattr(self, f) <= 1:
                raise ValueError(f"MotionConfig.{f} must be in (0, 1], got {getattr(self, f)}")


@dataclass(frozen=True, slots=True)
class PlannerConfig:
    """Every setting of a search (read from TOML with :meth:`from_toml`); the defaults are the paper's."""

    k: int = 30  # top-k symbolic plans merged into the state graph
    topk_timeout: float = 60.0  # s for K* (a wall-clock budget it never exceeds)
    # s the search waits for K* before it starts on a satisficing plan (K* then goes on in the
    # background and its plans join the graph when it finishes). K* ends in 0.1-0.6 s on the
    # paper's instances and, where it ends within a minute at Blocksworld n=10-20, mostly within
    # 2.1 s (benchmarks/results/kstar-wait/); a longer wait mostly waits for a K* that times out
    topk_wait: float = 3.0
    retries: int = 5  # refinement retries at a node before backtracking (the paper's K)
    max_backtracks: int = 3  # times one node may be resumed from
    max_revisits: int = 0  # times a branch may return to a discrete state it has been in
    # nodes of the tree one discrete state may hold (goals excepted); 0: no limit. The paper's 80
    # trials put at most 2 in one; at Blocksworld n=20 retries and backtracking put 100-1,300 nodes
    # into one state, each refining the action that had failed there
    max_state_nodes: int = 3
    timeout: float = 600.0  # s for the whole search
    workers: int = 0  # processes refining candidates; 0: one per core, 1: in this process
    seed: int = 0
    guide: str = "heuristic"
    # "all": refine every candidate action of a node, as the paper does, so the guide chooses among
    # every consistent successor; "lazy": refine them nearest-to-goal first, a batch at a time, and
    # stop at the first batch with a consistent successor; "auto": lazy for the heuristic guide
    # (which picks the nearest child anyway), all for bfs and vlm
    expansion: str = "auto"
    # lazy: how many candidates of one distance level make a batch; 0: the whole level. Fixed
    # here, not taken from the worker count, so that the result does not depend on how many
    # processes refine
    lazy_batch: int = 1
    # lazy: the rounds at a node (since it was last resumed) in which only the candidates nearest
    # to a goal are refined; in later rounds, as in the first with 1, a farther level is refined
    # when the nearest gives no consistent successor. More: an action whose refinements rarely
    # succeed is tried again before a longer plan is taken (the robot's time a judge counts)
    lazy_patience: int = 1
    # Replanning from failure: plans asked of the symbolic layer from a discrete state the tree
    # reached, with the actions already tried there forbidden as first steps, when a node has
    # used up its retries (once per node) and when the whole tree is exhausted. 0: never.
    replans: int = 1
    replan_timeout: float = 30.0  # s for one replanning call (at most a quarter of the time left)
    motion: MotionConfig = field(default_factory=MotionConfig)
    vlm: VLMConfig = field(default_factory=VLMConfig)

    def __post_init__(self) -> None:
        _validate(self, "")
        if not isinstance(self.motion, MotionConfig):
            raise ConfigError(f"motion must be a MotionConfig, got {_show(self.motion)}")
        if not isinstance(self.vlm, VLMConfig):
            raise ConfigError(f"vlm must be a VLMConfig, got {_show(self.vlm)}")
        _validate(self.motion, "motion.")

    @property
    def lazy(self) -> bool:
        """Whether a node's candidates are refined nearest-to-goal first, a batch at a time."""
        return self.expansion == "lazy" or (self.expansion == "auto" and self.guide == "heuristic")

    @property
    def worker_count(self) -> int:
        """The refinement processes to use: ``workers``, or one per core when it is 0."""
        return self.workers or (os.cpu_count() or 1)

    @classmethod
    def from_mapping(cls, data: Mapping, where: str = "config") -> PlannerConfig:
        """Build from plain data (a parsed TOML document); ``where`` names it in errors."""
        tables = {"motion": MotionConfig, "vlm": VLMConfig}

        def build(klass: type, d: object, path: str):
            names = [f.name for f in dataclasses.fields(klass)]
            if not isinstance(d, Mapping):
                table = path.rstrip(".")
                raise ConfigError(
                    f"{where}: {table} must be a table ([{table}]) with keys {', '.join(names)}, "
                    f"got {_show(d)} ({_kind(d)})"
                )
            unknown = sorted((k for k in d if k not in names), key=str)
            if unknown:
                raise ConfigError(f"{where}: unknown key {path}{unknown[0]}; valid: {', '.join(names)}")
            hints, ranges = _hints(klass), _ranges(klass)
            kw = {}
            for k, v in d.items():
                if klass is cls and k in tables:
                    kw[k] = build(tables[k], v, f"{k}.")
                    continue
                if isinstance(v, Mapping):
                    raise ConfigError(
                        f"{where}: {path}{k} is a table, expected {_type_text(hints[k]) or 'a value'}"
                        + (f" ({rng.text})" if (rng := ranges[k]) is not None else "")
                    )
                why = _check_value(path + k, v, hints[k], ranges[k])
                if why:
                    raise ConfigError(f"{where}: {why}")
                kw[k] = v
            try:
                return klass(**kw)
            except ConfigError as e:
                raise ConfigError(f"{where}: {e}") from None
            except (TypeError, ValueError) as e:  # a check of the dataclass itself (MotionConfig's)
                text = str(e).replace(f"{klass.__name__}.", path)
                raise ConfigError(f"{where}: {text}") from None

        if not isinstance(data, Mapping):
            raise ConfigError(f"{where}: expected a table of settings, got {_kind(data)}")
        return build(cls, data, "")

    @classmethod
    def from_toml(cls, path: str | Path) -> PlannerConfig:
        """The configuration a TOML file sets (unknown keys and bad values refused, naming the file)."""
        path = Path(path)
        try:
            data = tomllib.loads(path.read_text(encoding="utf-8"))
        except OSError as e:
            raise ConfigError(f"{path}: cannot read: {e.strerror or e}") from None
        except UnicodeDecodeError as e:
            raise ConfigError(f"{path}: not UTF-8 text (byte at offset {e.start}), expected TOML") from None
        except tomllib.TOMLDecodeError as e:
            raise ConfigError(f"{path}: not valid TOML: {e}") from None
        except RecursionError:
            raise ConfigError(f"{path}: not valid TOML: nested too deeply") from None
        return cls.from_mapping(data, str(path))
