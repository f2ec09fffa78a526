"""The planner's configuration: frozen dataclasses, one per stage, composed into one, loadable
from TOML and passed in explicitly (there is no global settings object)."""

from __future__ import annotations

import dataclasses
import os
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

from kinotamp.errors import ConfigError
from kinotamp.motion.refine import MotionConfig

__all__ = ["ConfigError", "GUIDES", "EXPANSIONS", "VLMConfig", "PlannerConfig"]

GUIDES = ("heuristic", "bfs", "vlm")
EXPANSIONS = ("auto", "all", "lazy")


@dataclass(frozen=True, slots=True)
class VLMConfig:
    """An OpenAI-compatible chat-completions endpoint. Unset values come from the environment:
    ``KINOTAMP_VLM_BASE_URL`` (or ``OPENAI_BASE_URL``), ``KINOTAMP_VLM_MODEL`` and
    ``KINOTAMP_VLM_API_KEY`` (or ``OPENAI_API_KEY``)."""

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

    def resolved(self) -> VLMConfig:
        env = os.environ
        return dataclasses.replace(
            self,
            base_url=self.base_url or env.get("KINOTAMP_VLM_BASE_URL") or env.get("OPENAI_BASE_URL"),
            model=self.model or env.get("KINOTAMP_VLM_MODEL"),
            api_key=self.api_key or env.get("KINOTAMP_VLM_API_KEY") or env.get("OPENAI_API_KEY"),
        )


@dataclass(frozen=True, slots=True)
class PlannerConfig:
    k: int = 30  # top-k symbolic plans merged into the state graph
    topk_timeout: float = 60.0  # s for K*
    retries: int = 5  # refinement retries at a node before backtracking (the paper's K)
    max_backtracks: int = 3  # times one node may be resumed from
    max_revisits: int = 1  # times a branch may return to a discrete state it has been in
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
    motion: MotionConfig = field(default_factory=MotionConfig)
    vlm: VLMConfig = field(default_factory=VLMConfig)

    def __post_init__(self) -> None:
        if self.guide not in GUIDES:
            raise ConfigError(f"guide must be one of {', '.join(GUIDES)}, got '{self.guide}'")
        if self.expansion not in EXPANSIONS:
            raise ConfigError(f"expansion must be one of {', '.join(EXPANSIONS)}, got '{self.expansion}'")
        for name in ("k", "max_backtracks"):
            if getattr(self, name) < 1:
                raise ConfigError(f"{name} must be at least 1, got {getattr(self, name)}")
        if self.lazy_batch < 0:
            raise ConfigError(f"lazy_batch must be 0 (a whole distance level) or more, got {self.lazy_batch}")
        if self.retries < 0:
            raise ConfigError(f"retries must be 0 or more, got {self.retries}")
        if not self.timeout > 0:
            raise ConfigError(f"timeout must be positive, got {self.timeout}")
        if self.workers < 0:
            raise ConfigError(f"workers must be 0 (one per core) or more, got {self.workers}")

    @property
    def lazy(self) -> bool:
        """Whether a node's candidates are refined nearest-to-goal first, a batch at a time."""
        return self.expansion == "lazy" or (self.expansion == "auto" and self.guide == "heuristic")

    @property
    def worker_count(self) -> int:
        return self.workers or (os.cpu_count() or 1)

    @classmethod
    def from_mapping(cls, data: dict, where: str = "config") -> PlannerConfig:
        def build(klass, d: dict, path: str):
            names = {f.name: f for f in dataclasses.fields(klass)}
            unknown = sorted(set(d) - set(names))
            if unknown:
                raise ConfigError(f"{where}: unknown key {path}{unknown[0]}; valid: {', '.join(names)}")
            kw = {}
            for k, v in d.items():
                if k == "motion":
                    kw[k] = build(MotionConfig, v, "motion.")
                elif k == "vlm":
                    kw[k] = build(VLMConfig, v, "vlm.")
                else:
                    kw[k] = v
            try:
                return klass(**kw)
            except (TypeError, ValueError) as e:
                raise ConfigError(f"{where}: {e}") from None

        return build(cls, data, "")

    @classmethod
    def from_toml(cls, path: str | Path) -> PlannerConfig:
        path = Path(path)
        try:
            data = tomllib.loads(path.read_text(encoding="utf-8"))
        except OSError as e:
            raise ConfigError(f"{path}: cannot read: {e.strerror}") from None
        except tomllib.TOMLDecodeError as e:
            raise ConfigError(f"{path}: not valid TOML: {e}") from None
        return cls.from_mapping(data, str(path))
