"""The continuous state of a world at one instant, as data: a :class:`Snapshot` of the simulator
(what a hybrid node stores instead of a model) and the :class:`CarryRef` of an object in the hand.

:class:`kinotamp.world.World` takes and restores them; nothing here needs MuJoCo.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["CarryRef", "SleepState", "Snapshot"]


@dataclass(frozen=True, slots=True)
class CarryRef:
    """How an object sat in the hand when the fingers closed on it: the reference that slip is
    measured against from the grasp to the release (across the pick and the place)."""

    name: str
    pos: np.ndarray  # (3,) object position in the tool frame
    rot: np.ndarray  # (3, 3) object orientation in the tool frame


@dataclass(frozen=True, slots=True)
class Snapshot:
    """The full dynamic state of a world at one instant (and the grasp reference, if carrying)."""

    time: float
    qpos: np.ndarray
    qvel: np.ndarray
    act: np.ndarray
    ctrl: np.ndarray
    qacc_warmstart: np.ndarray
    mocap_pos: np.ndarray
    mocap_quat: np.ndarray
    carry: CarryRef | None = None
    sleep: SleepState | None = None  # MuJoCo's sleeping islands (None: all awake)


@dataclass(frozen=True, slots=True)
class SleepState:
    """Which kinematic trees of a world are asleep: ``mjData.tree_asleep`` (negative awake,
    counting up towards sleep; non-negative asleep, an index cycle of the trees of one island)
    and the arrays and counts MuJoCo derives from it, in the order the world reads them."""

    arrays: tuple[np.ndarray, ...]
    counts: tuple[int, ...]
