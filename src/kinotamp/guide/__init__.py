"""The guides: each chooses the successor to follow and the node to back up to.

What a guide is (:class:`~kinotamp.model.Guide`, :class:`~kinotamp.model.GuideContext`,
:class:`~kinotamp.model.Choice`) is defined in :mod:`kinotamp.model.guide`, which the search
imports; this package holds the implementations.
"""

from kinotamp.guide.bfs import BFSGuide
from kinotamp.guide.heuristic import HeuristicGuide
from kinotamp.guide.vlm import VLMGuide

__all__ = ["BFSGuide", "HeuristicGuide", "VLMGuide"]
