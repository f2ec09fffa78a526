"""A plan's joint trajectory as an episode for LIBERO's judge: one target per 20 Hz control step
(the 7 arm joints and the gripper command) from the timed segments of a solution.

Plans for LIBERO are made with ``panda-robosuite``, whose joints are capped at :data:`MAX_SPEED`,
the speed robosuite's ``JOINT_POSITION`` controller follows within 0.03 rad at the judge's kp 3000
(``benchmarks/results/libero-tracking/``), so their segments are sent as timed. A segment that is
faster all the same (a plan made with another robot file) is slowed down as a whole (its path
unchanged, its accelerations lower too) and followed by :data:`DWELL_STEPS` steps at its end,
where the arm catches up with it; timing such a segment again along its waypoints with the
robot's accelerations (:func:`episode_targets` given ``acc_limits``) is the other way. A segment
that closes or opens the hand lasts at least :data:`GRIP_SECONDS`, the time LIBERO's gripper takes
to close on an object. The gripper column is robosuite's own gripper command for the segment's
commanded finger opening: 1 closed, -1 fully open, ``1 - 2 opening / travel`` between (the judge
steps the gripper there and holds it: :mod:`kinotamp.libero.worker`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from kinotamp.model.refinement import Segment

__all__ = ["CONTROL_DT", "MAX_SPEED", "GRIP_SECONDS", "DWELL_STEPS", "episode_targets", "gripper_command"]

CONTROL_DT = 0.05  # s: LIBERO's 20 Hz
MAX_SPEED = 0.7  # rad/s: the fastest a joint is asked to move (what kp 3000 follows within 0.03 rad)
GRIP_SECONDS = 0.6  # s: a grasp or a release lasts at least this long
DWELL_STEPS = 3  # control steps at the end of a slowed segment, for the arm to catch up


def _sample(q: np.ndarray, dt: float, t: float) -> np.ndarray:
    """The position at time ``t`` of samples ``q`` taken every ``dt`` (linear between them)."""
    x = min(max(t / dt, 0.0), len(q) - 1.0)
    i = min(int(math.floor(x)), len(q) - 2) if len(q) > 1 else 0
    if len(q) == 1:
        return q[0].copy()
    f = x - i
    return (1 - f) * q[i] + f * q[i + 1]


def _slowed(s: Segment, acc_limits: np.ndarray) -> tuple[np.ndarray, float, float]:
    """The segment's samples, their period and how much slower than planned they are to be sent:
    timed again along its waypoints when it is faster than :data:`MAX_SPEED`."""
    from kinotamp.motion.timing import time_parameterise

    q, dt = np.asarray(s.trajectory.q, float), s.trajectory.dt
    peak = float(np.abs(np.diff(q, axis=0)).max() / dt) if len(q) > 1 else 0.0
    if peak <= MAX_SPEED:
        return q, dt, 1.0
    way = np.asarray(s.trajectory.waypoints, float)
    if (
        s.carrying is None
        and len(way) >= 2
        and np.allclose(way[0], q[0], atol=1e-4)
        and np.allclose(way[-1], q[-1], atol=1e-4)
    ):
        again = time_parameterise(way, np.full(q.shape[1], MAX_SPEED), acc_limits, dt)
        return np.asarray(again.q, float), dt, 1.0
    return q, dt, peak / MAX_SPEED  # no waypoints to follow: the same samples, slowed uniformly


def gripper_command(opening: float, finger_travel: float) -> float:
    """robosuite's gripper command that holds each finger ``opening`` m open (of ``finger_travel``):
    1 closed, -1 fully open, rounded to 1e-6."""
    frac = min(1.0, max(0.0, opening / finger_travel))
    return round(1.0 - 2.0 * frac, 6)


def episode_targets(
    segments: Sequence[Segment], finger_travel: float, acc_limits: Sequence[float] | None = None
) -> np.ndarray:
    """(N, 8) targets, one per control step, of the segments in order: joints and gripper
    (``finger_travel``: each finger's full opening, m, as the segments command it;
    ``acc_limits``: the arm's, rad/s^2, for timing a segment again; None: slow it uniformly)."""
    rows = []
    for s in segments:
        if acc_limits is None:
            q, dt = np.asarray(s.trajectory.q, float), s.trajectory.dt
            peak = float(np.abs(np.diff(q, axis=0)).max() / dt) if len(q) > 1 else 0.0
            slow = max(1.0, peak / MAX_SPEED)
        else:
            q, dt, slow = _slowed(s, np.asarray(acc_limits, float))
        duration = (len(q) - 1) * dt
        grip = gripper_command(s.gripper, finger_travel)
        length = duration * slow
        if s.label in ("grasp", "release"):
            length = max(length, GRIP_SECONDS)
        n = max(1, math.ceil(length / CONTROL_DT - 1e-9))
        for k in range(1, n + 1):
            t = min(duration, k * CONTROL_DT / slow)
            rows.append([*_sample(q, dt, t), grip])
        if slow > 1.0:
            rows += [rows[-1]] * DWELL_STEPS
    return np.array(rows, float).reshape(-1, 8)
