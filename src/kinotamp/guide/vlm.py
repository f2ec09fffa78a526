"""A vision-language model as the guide, through any OpenAI-compatible chat-completions endpoint.

Successor prompt: the domain and problem, the current node's four views (a 2x2 composite) and
each candidate successor's, with its action; the model answers ``{"choice": i, "reason": ...}``.
Backtrack prompt: the current node's views and a picture of the goal, the search tree as JSON
(trimmed to what a decision needs) and the violation feedback; it answers
``{"node": "h12", "reason": ...}`` naming one of the listed candidates.

Answers are validated (JSON, the index in range, the node a candidate). A malformed answer, a
timeout or an HTTP error is retried (``VLMConfig.retries`` times, telling the model what was
wrong), then the offline heuristic decides and the fallback is recorded. A decision never outlasts
the search's time (``GuideContext.deadline``): each request's timeout is the lesser of
``VLMConfig.timeout`` and the time left, and no request (first or retry) starts with less than
``MIN_REQUEST_S`` left; the heuristic decides then. Every request and its
answer are cached on disk under the SHA-256 of the request (text and images); in replay-only mode
the endpoint is never called. Calls, tokens, latency and errors go into :class:`GuideStats`.
"""

from __future__ import annotations

import base64
import hashlib
import io
import json
import re
import time
from collections.abc import Callable
from pathlib import Path
from typing import TypeVar

import numpy as np

from kinotamp.config import VLMConfig
from kinotamp.errors import GuideError
from kinotamp.fileio import write_text_atomic
from kinotamp.guide.heuristic import HeuristicGuide
from kinotamp.model.guide import Choice, GuideContext, GuideStats
from kinotamp.model.tree import HybridNode
from kinotamp.model.violations import Violation

__all__ = ["VLMGuide", "parse_answer", "MIN_REQUEST_S"]

MIN_REQUEST_S = 0.5  # s: a model request is not started with less time left than this

SYSTEM = (
    "You guide a robot task-and-motion planner. Every action you are shown was executed in a physics "
    "simulator. Look at the images and pick the option most likely to lead to the goal. Answer with one "
    "JSON object and nothing else."
)

T = TypeVar("T")  # what a validated answer is (a child's index, a node)


def _png_data_url(image: np.ndarray) -> str:
    from PIL import Image

    buf = io.BytesIO()
    Image.fromarray(image).save(buf, format="PNG", optimize=False)
    return "data:image/png;base64," + base64.b64encode(buf.getvalue()).decode("ascii")


def _composite(views: dict[str, np.ndarray]) -> np.ndarray:
    from kinotamp.world.render import composite

    return composite(views)


def parse_answer(text: str) -> dict:
    """The first JSON object in a model's answer (code fences allowed); ValueError otherwise."""
    m = re.search(r"\{.*\}", text or "", flags=re.S)
    if not m:
        raise ValueError(f"no JSON object in the answer: {text[:120]!r}")
    try:
        data = json.loads(m.group(0))
    except json.JSONDecodeError as e:
        raise ValueError(f"the answer is not valid JSON ({e.msg}): {m.group(0)[:120]!r}") from None
    except RecursionError:  # a hostile answer nested deeper than the parser goes
        raise ValueError("the answer is nested too deeply to read") from None
    if not isinstance(data, dict):
        raise ValueError("the answer is not a JSON object")
    return data


def _short(value, limit: int = 80) -> str:
    """``repr(value)`` cut to ``limit`` characters: an answer's bad value, quoted back to it."""
    text = repr(value)
    return text if len(text) <= limit else text[: limit - 3] + "..."


def _tree_summary(ctx: GuideContext) -> list[dict]:
    out = []
    for n in ctx.tree.nodes:
        fails = [f"{a.action}: {a.violation}" for a in n.attempts if a.violation is not None][-4:]
        out.append(
            {
                "name": n.name,
                "parent": None if n.parent is None else f"h{n.parent}",
                "action": n.action,
                "depth": n.depth,
                "actions_to_goal": n.distance,
                "children": [f"h{c}" for c in n.children],
                "exhausted": n.exhausted,
                "recent_failures": fails,
            }
        )
    return out


class VLMGuide:
    """A guide that asks a vision-language model, with the nodes' camera views; falls back to another
    guide."""

    name = "vlm"

    def __init__(self, config: VLMConfig, fallback=None, client=None) -> None:
        self.config = config.resolved()
        self.fallback = fallback or HeuristicGuide()
        self.stats = GuideStats()
        c = self.config
        if not c.replay_only and not c.has_endpoint:
            raise GuideError(
                "the vlm guide needs an endpoint and a model: set OPENAI_API_KEY (the official endpoint, "
                "model gpt-4o), or give --vlm-base-url and --vlm-model (or KINOTAMP_VLM_BASE_URL and "
                "KINOTAMP_VLM_MODEL), or --vlm-replay with --vlm-cache"
            )
        if c.replay_only and not c.cache_dir:
            raise GuideError("--vlm-replay answers from the cache only: give --vlm-cache DIR too")
        self.model = c.model or "replay"
        self._client = client
        self.transcript: list[dict] = []  # (kind, answer, reason, fallback) per decision

    # -- the endpoint ---------------------------------------------------------------------------

    def _openai(self):
        if self._client is None:
            from openai import OpenAI

            c = self.config
            self._client = OpenAI(
                base_url=c.base_url, api_key=c.api_key or "not-needed", timeout=c.timeout, max_retries=0
            )
        return self._client

    def _cache_path(self, request: dict) -> Path | None:
        if not self.config.cache_dir:
            return None
        key = hashlib.sha256(json.dumps(request, sort_keys=True).encode("utf-8")).hexdigest()
        return Path(self.config.cache_dir) / f"{key}.json"

    def _complete(self, messages: list[dict], timeout: float | None = None) -> str:
        """One request: from the cache, or from the endpoint (then cached) within ``timeout`` s
        (default ``VLMConfig.timeout``)."""
        request = {"model": self.model, "temperature": self.config.temperature, "messages": messages}
        path = self._cache_path(request)
        if path is not None and path.is_file():
            self.stats.cache_hits += 1
            return json.loads(path.read_text(encoding="utf-8"))["answer"]
        if self.config.replay_only:
            raise LookupError("replay-only: this request is not in the cache")
        t0 = time.perf_counter()
        self.stats.model_requests += 1
        resp = self._openai().chat.completions.create(
            model=self.model,
            messages=messages,
            temperature=self.config.temperature,
            timeout=self.config.timeout if timeout is None else timeout,
        )
        self.stats.latency += time.perf_counter() - t0
        usage = getattr(resp, "usage", None)
        if usage is not None:
            self.stats.prompt_tokens += int(getattr(usage, "prompt_tokens", 0) or 0)
            self.stats.completion_tokens += int(getattr(usage, "completion_tokens", 0) or 0)
        answer = resp.choices[0].message.content or ""
        if path is not None:
            write_text_atomic(
                path, json.dumps({"request_sha256": path.stem, "model": self.model, "answer": answer})
            )
        return answer

    def _decide(
        self, kind: str, messages: list[dict], validate: Callable[[dict], T], ctx: GuideContext | None = None
    ) -> tuple[T, str] | None:
        """Ask, validate, retry with the error, all within ``ctx``'s deadline; None when every try
        failed or the time ran out."""
        for _attempt in range(self.config.retries + 1):
            left = None if ctx is None else ctx.time_left()
            if left is not None and left < MIN_REQUEST_S:
                self.stats.errors.append(
                    f"{kind}: the search's time is up ({max(left, 0.0):.1f} s left), no further model request"
                )
                break
            try:
                text = self._complete(messages, None if left is None else min(self.config.timeout, left))
            except Exception as e:  # timeouts, HTTP errors, a cache miss in replay mode
                self.stats.errors.append(f"{kind}: {type(e).__name__}: {str(e)[:160]}")
                continue
            try:
                data = parse_answer(text)
                return validate(data), str(data.get("reason", ""))[:500]
            except ValueError as e:
                self.stats.errors.append(f"{kind}: {e}")
                messages = [
                    *messages,
                    {"role": "assistant", "content": text},
                    {
                        "role": "user",
                        "content": f"That answer cannot be used: {e}. "
                        "Answer again with the JSON object only.",
                    },
                ]
        return None

    # -- the two decisions ----------------------------------------------------------------------

    def _header(self, ctx: GuideContext) -> str:
        return f"PDDL domain:\n{ctx.domain_text}\nPDDL problem:\n{ctx.problem_text}\n"

    def choose_successor(self, ctx: GuideContext, node: HybridNode, children: list[HybridNode]) -> Choice:
        """The child the model picks (no request for a single child); the fallback's choice on a bad
        answer."""
        self.stats.calls += 1
        if len(children) == 1:
            self.transcript.append(
                {
                    "kind": "successor",
                    "node": node.name,
                    "answer": children[0].name,
                    "reason": "the only successor",
                }
            )
            return Choice(children[0].id, "the only successor")
        content: list[dict] = [
            {
                "type": "text",
                "text": self._header(ctx)
                + (f"\nThe robot is at node {node.name}; its four views (front, top / left, right) follow."),
            },
            {"type": "image_url", "image_url": {"url": _png_data_url(_composite(ctx.views(node)))}},
        ]
        for i, c in enumerate(children):
            content.append(
                {
                    "type": "text",
                    "text": f"Candidate {i}: action '{c.action}' leads to {c.name}, "
                    f"{c.distance} symbolic actions from the goal. Its views:",
                }
            )
            content.append(
                {"type": "image_url", "image_url": {"url": _png_data_url(_composite(ctx.views(c)))}}
            )
        content.append(
            {
                "type": "text",
                "text": "Which candidate should the robot take? Answer "
                f'{{"choice": <0..{len(children) - 1}>, "reason": "<one sentence>"}}.',
            }
        )

        def validate(data: dict) -> int:
            i = data.get("choice")
            if not isinstance(i, int) or isinstance(i, bool) or not 0 <= i < len(children):
                raise ValueError(
                    f"'choice' must be an integer from 0 to {len(children) - 1}, got {_short(i)}"
                )
            return i

        messages: list[dict] = [{"role": "system", "content": SYSTEM}, {"role": "user", "content": content}]
        got = self._decide("successor", messages, validate, ctx)
        if got is None:
            return self._fallback("successor", node, self.fallback.choose_successor(ctx, node, children))
        i, reason = got
        self.transcript.append(
            {"kind": "successor", "node": node.name, "answer": children[i].name, "reason": reason}
        )
        return Choice(children[i].id, reason or f"model chose candidate {i}")

    def choose_backtrack(
        self, ctx: GuideContext, stuck: HybridNode, candidates: list[HybridNode], feedback: list[Violation]
    ) -> Choice:
        """The node the model picks to resume from, given the failures; the fallback's choice on a bad
        answer."""
        self.stats.calls += 1
        names = {c.name: c for c in candidates}
        content: list[dict] = [
            {
                "type": "text",
                "text": self._header(ctx)
                + (
                    f"\nThe search is stuck at {stuck.name}: no action from there could be executed. "
                    "Its views:"
                ),
            },
            {"type": "image_url", "image_url": {"url": _png_data_url(_composite(ctx.views(stuck)))}},
        ]
        goal = ctx.goal_views()
        if goal is not None:
            content += [
                {"type": "text", "text": "A picture of the goal:"},
                {"type": "image_url", "image_url": {"url": _png_data_url(_composite(goal))}},
            ]
        content.append(
            {
                "type": "text",
                "text": "Violation feedback from the failed attempts:\n"
                + "\n".join(f"- {v}" for v in feedback)
                + "\nThe search tree (JSON):\n"
                + json.dumps(_tree_summary(ctx))
                + f"\nNodes you may back up to: {', '.join(sorted(names, key=lambda s: int(s[1:])))}.\n"
                "Which node should the search resume from? "
                'Answer {"node": "<name>", "reason": "<one sentence>"}.',
            }
        )

        def validate(data: dict) -> HybridNode:
            name = data.get("node")
            if isinstance(name, int) and not isinstance(name, bool):
                name = f"h{name}"
            if not isinstance(name, str) or name not in names:  # a list or an object is no name either
                raise ValueError(f"'node' must name one of the listed nodes, got {_short(name)}")
            return names[name]

        messages: list[dict] = [{"role": "system", "content": SYSTEM}, {"role": "user", "content": content}]
        got = self._decide("backtrack", messages, validate, ctx)
        if got is None:
            return self._fallback(
                "backtrack", stuck, self.fallback.choose_backtrack(ctx, stuck, candidates, feedback)
            )
        n, reason = got
        self.transcript.append({"kind": "backtrack", "node": stuck.name, "answer": n.name, "reason": reason})
        return Choice(n.id, reason or f"model chose {n.name}")

    def _fallback(self, kind: str, node: HybridNode, choice: Choice) -> Choice:
        self.stats.fallbacks += 1
        self.transcript.append(
            {
                "kind": kind,
                "node": node.name,
                "answer": f"h{choice.node}",
                "reason": f"heuristic fallback: {choice.reason}",
                "fallback": True,
            }
        )
        return Choice(choice.node, f"heuristic fallback: {choice.reason}", True)
