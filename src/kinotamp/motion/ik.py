"""Inverse kinematics of the tool frame with mink, on the arm's joints only, within joint limits.

An :class:`IKSolver` owns a robot-only model (the same robot build as the world, base placed the
same), so solving never touches the simulation. :meth:`IKSolver.solve` runs mink's differential IK
(a QP over joint velocities with :class:`mink.ConfigurationLimit`) from the seed, then from the
home pose, then from random restarts drawn from the caller's generator, until the pose is within
``pos_tol`` metres and ``rot_tol`` radians. ``IKResult.converged`` is False when no start did.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import mink
import mujoco
import numpy as np
import numpy.typing as npt

from kinotamp.geometry import Pose, rotation_angle
from kinotamp.world.mujoco_world import World
from kinotamp.world.robots import build_robot, place_base

__all__ = ["IKResult", "IKSolver", "POS_TOL", "ROT_TOL"]

POS_TOL = 1e-3  # m
ROT_TOL = 1e-2  # rad

logging.getLogger("mink").setLevel(logging.ERROR)


@dataclass(frozen=True, slots=True)
class IKResult:
    """An IK solution: the joints, the remaining errors and whether it converged."""

    q: np.ndarray
    pos_error: float
    rot_error: float
    converged: bool
    restarts: int
    iterations: int


class IKSolver:
    """Tool-frame IK for one world's robot."""

    def __init__(self, world: World, max_iters: int = 60) -> None:
        spec, robot = build_robot(world.robot.key or world.robot.name)
        place_base(spec, robot, world.scene.robot_base)
        self.model = spec.compile()
        m = self.model
        self.arm_qpos = np.array([m.jnt_qposadr[m.joint(j).id] for j in robot.arm_joints])
        self.limits = np.array([m.jnt_range[m.joint(j).id] for j in robot.arm_joints])
        other = [
            i for i in range(m.nv) if i not in {int(m.jnt_dofadr[m.joint(j).id]) for j in robot.arm_joints}
        ]
        self.home = np.array(robot.home)
        self.conf = mink.Configuration(m)
        self.task = mink.FrameTask(
            robot.tcp_site, "site", position_cost=1.0, orientation_cost=0.5, lm_damping=1e-2
        )
        self.ik_limits = [mink.ConfigurationLimit(m)]
        self.constraints = [mink.DofFreezingTask(m, dof_indices=other)] if other else []
        self.tcp = m.site(robot.tcp_site).id
        self.max_iters = max_iters
        self.calls = 0

    def fk(self, q: npt.ArrayLike) -> Pose:
        """The tool centre point's pose at joints ``q``."""
        d = self.conf.data
        d.qpos[self.arm_qpos] = q
        mujoco.mj_kinematics(self.model, d)
        return Pose(d.site_xpos[self.tcp].copy(), d.site_xmat[self.tcp].reshape(3, 3).copy())

    def _descend(self, target: Pose, q0: np.ndarray, pos_tol: float, rot_tol: float):
        q = self.conf.q.copy()
        q[self.arm_qpos] = np.clip(q0, self.limits[:, 0], self.limits[:, 1])
        self.conf.update(q)
        self.task.set_target(
            mink.SE3.from_rotation_and_translation(mink.SO3.from_matrix(target.rot), target.pos)
        )
        for it in range(1, self.max_iters + 1):
            v = mink.solve_ik(
                self.conf,
                [self.task],
                1.0,
                "daqp",
                damping=1e-3,
                limits=self.ik_limits,
                constraints=self.constraints,
            )
            self.conf.integrate_inplace(v, 1.0)
            pose = self.fk(self.conf.q[self.arm_qpos])
            pe = float(np.linalg.norm(pose.pos - target.pos))
            re = rotation_angle(pose.rot, target.rot)
            if pe < pos_tol and re < rot_tol:
                return self.conf.q[self.arm_qpos].copy(), pe, re, it
            if np.abs(v).max() < 1e-5:  # stuck in a local minimum or at a limit
                break
        return self.conf.q[self.arm_qpos].copy(), pe, re, it

    def solve(
        self,
        target: Pose,
        seed_q: npt.ArrayLike,
        rng: np.random.Generator,
        restarts: int = 4,
        pos_tol: float = POS_TOL,
        rot_tol: float = ROT_TOL,
    ) -> IKResult:
        """A configuration whose tool frame is ``target``: from ``seed_q``, home, then random starts."""
        self.calls += 1
        starts = [np.asarray(seed_q, float), self.home]
        best: tuple[np.ndarray, float, float] | None = None
        iters = 0
        for k in range(restarts + 2):
            q0 = starts[k] if k < len(starts) else rng.uniform(self.limits[:, 0], self.limits[:, 1])
            q, pe, re, it = self._descend(target, q0, pos_tol, rot_tol)
            iters += it
            ok = pe < pos_tol and re < rot_tol
            if best is None or pe + 0.1 * re < best[1] + 0.1 * best[2]:
                best = (q, pe, re)
            if ok:
                within = np.all(q >= self.limits[:, 0] - 1e-6) and np.all(q <= self.limits[:, 1] + 1e-6)
                if within:
                    return IKResult(q, pe, re, True, k, iters)
        assert best is not None  # restarts + 2 >= 2 tries
        q, pe, re = best
        return IKResult(q, pe, re, False, restarts, iters)
