"""Quality measures of a retargeted trajectory (thesis §5.3): orientation errors, stance sliding,
the swaying effect and joint-limit violations. All positions are recomputed from the trajectory by
forward kinematics, independently of how the base was made.

Taught in ``book/07_mocap_and_retargeting.ipynb``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from adherent_lite.checks import as_array, as_count
from adherent_lite.retarget.base import SoleKinematics


def orientation_error_summary(traj) -> dict[str, tuple[float, float]]:
    """Per target link: (mean, max) angle between the link and its Eq. (5.1.1) target, degrees."""
    err = np.degrees(traj.orientation_errors)
    return {link: (float(err[:, i].mean()), float(err[:, i].max())) for i, link in enumerate(traj.link_names)}


def vertex_positions(robot, traj) -> np.ndarray:
    """(N, 8, 3) world positions of the 8 sole vertices along the trajectory (FK)."""
    kin = SoleKinematics(robot)
    return np.array([kin.relative_vertices(H[:3, :3], s) for H, s in zip(traj.base_poses, traj.joint_positions)]) \
        + traj.base_positions[:, None, :]


@dataclass(frozen=True)
class Sliding:
    """Horizontal drift of the support vertex while it is the support (thesis §5.3.1).

    A *stance* is a maximal run of frames with the same support vertex. ``drift[i]`` (m) is the
    largest horizontal distance of the vertex from where it was at the run's first frame;
    ``speed`` (N,) the vertex's horizontal speed [m/s] at frames whose support vertex equals the
    previous frame's (0 elsewhere).
    """

    starts: np.ndarray
    stops: np.ndarray
    drift: np.ndarray
    speed: np.ndarray

    @property
    def max_drift(self) -> float:
        return float(self.drift.max()) if self.drift.size else 0.0


def support_sliding(robot, traj, min_frames: int = 2) -> Sliding:
    """Stance-by-stance drift of the support vertex (see :class:`Sliding`); stances shorter than
    ``min_frames`` are ignored."""
    min_frames = as_count(min_frames, "min_frames")
    P = vertex_positions(robot, traj)
    v = traj.support_vertex
    N = traj.n_frames
    p = P[np.arange(N), v, :2]
    change = np.flatnonzero(np.diff(v) != 0) + 1
    starts = np.concatenate([[0], change])
    stops = np.concatenate([change, [N]])
    keep = (stops - starts) >= min_frames
    drift = np.array([np.max(np.linalg.norm(p[a:b] - p[a], axis=1)) for a, b in zip(starts[keep], stops[keep])])
    dt = np.diff(traj.t)
    same = v[1:] == v[:-1]
    speed = np.zeros(N)
    speed[1:] = np.where(same, np.linalg.norm(np.diff(p, axis=0), axis=1) / dt, 0.0)
    return Sliding(starts[keep], stops[keep], drift, speed)


def swaying(robot, traj) -> dict:
    """The swaying effect of §5.3: base speed against the speed the legs account for.

    ``base_speed`` (N,) is the horizontal speed of the base; ``odometry_speed`` (N,) the speed leg
    odometry gives, −d/dt of the support vertex seen from the base (while the support vertex does
    not change). A feasible base moves exactly as its legs push it (``ratio`` = 1); a base copied from
    a longer-legged human moves faster than its pace (``ratio`` > 1). ``step_frequency`` counts
    changes of support foot per second.
    """
    P = vertex_positions(robot, traj)
    v = traj.support_vertex
    N = traj.n_frames
    rel = P[np.arange(N), v, :2] - traj.base_positions[:, :2]
    dt = np.diff(traj.t)
    same = v[1:] == v[:-1]
    rel_prev_same_vertex = P[np.arange(N - 1), v[1:], :2] - traj.base_positions[:-1, :2]
    odo = np.zeros(N)
    odo[1:] = np.where(same, np.linalg.norm(rel[1:] - rel_prev_same_vertex, axis=1) / dt, np.nan)
    base = np.zeros(N)
    base[1:] = np.linalg.norm(np.diff(traj.base_positions[:, :2], axis=0), axis=1) / dt
    ok = np.isfinite(odo)
    ok[0] = False
    switches = int(np.sum(traj.support_foot[1:] != traj.support_foot[:-1]))
    return {"base_speed": base, "odometry_speed": odo,
            "ratio": float(base[ok].sum() / max(odo[ok].sum(), 1e-12)),
            "step_frequency": switches / max(float(traj.t[-1] - traj.t[0]), 1e-12)}


def joint_limit_violations(robot, joint_positions, tol: float = 1e-9) -> dict[str, float]:
    """Joints whose positions leave [lower − tol, upper + tol], mapped to the worst excess [rad]."""
    s = as_array(joint_positions, ("N", robot.n_joints), "joint_positions")
    excess = np.maximum(robot.lower_limits - s, s - robot.upper_limits).max(axis=0)
    return {name: float(e) for name, e in zip(robot.joint_names, excess) if e > tol}
