"""Guides choose the successor to follow and the node to back up to (see :class:`Guide`)."""

from kinotamp.guide.base import Choice, Guide, GuideContext, GuideStats
from kinotamp.guide.bfs import BFSGuide
from kinotamp.guide.heuristic import HeuristicGuide
from kinotamp.guide.vlm import VLMGuide

__all__ = ["Choice", "Guide", "GuideContext", "GuideStats", "BFSGuide", "HeuristicGuide", "VLMGuide"]
