"""Matplotlib pictures of the robot (the headless fallback of the meshcat scenes)."""

from __future__ import annotations

import numpy as np

_END_FRAMES = ("l_sole", "r_sole", "l_hand", "r_hand", "head")


def skeleton_segments(robot, H_base, s) -> list[tuple[np.ndarray, np.ndarray]]:
    """Segments (start, end) joining each joint origin to its parent's, plus the end frames.

    Uses pinocchio forward kinematics (the fast path); world coordinates.
    """
    import pinocchio as pin

    model, data = robot.model, robot.new_data()
    pin.framesForwardKinematics(model, data, robot.q_pin(H_base, s))
    segments = []
    for j in range(2, model.njoints):
        segments.append((data.oMi[model.parents[j]].translation.copy(), data.oMi[j].translation.copy()))
    for name in _END_FRAMES:
        frame = model.frames[robot.frame_id(name)]
        segments.append((data.oMi[frame.parentJoint].translation.copy(), data.oMf[robot.frame_id(name)].translation.copy()))
    return segments


def plot_robot_skeleton(ax, robot, H_base, s, color="tab:blue", feet: bool = True, label: str | None = None):
    """Draw a stick figure of ``robot`` on a 3D matplotlib axis, with the sole rectangles.

    >>> import matplotlib
    >>> matplotlib.use("Agg")
    >>> import matplotlib.pyplot as plt
    >>> from adherent_lite.robots import icub
    >>> robot = icub()
    >>> H = np.eye(4); H[2, 3] = 0.6
    >>> ax = plt.figure().add_subplot(projection="3d")
    >>> plot_robot_skeleton(ax, robot, H, robot.neutral_joints()) is ax
    True
    """
    import pinocchio as pin

    for k, (a, b) in enumerate(skeleton_segments(robot, H_base, s)):
        ax.plot(*np.stack([a, b]).T, color=color, lw=2, marker="o", ms=2, label=label if k == 0 else None)
    if feet:
        data = robot.new_data()
        pin.framesForwardKinematics(robot.model, data, robot.q_pin(H_base, s))
        for foot in ("left", "right"):
            rect = robot.sole_rectangle(foot)
            H = data.oMf[robot.frame_id(rect.frame)].homogeneous
            corners = rect.corners() @ H[:3, :3].T + H[:3, 3]
            loop = np.vstack([corners, corners[:1]])
            ax.plot(*loop.T, color="k", lw=1)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_zlabel("z [m]")
    _equal_3d(ax)
    return ax


def _equal_3d(ax) -> None:
    limits = np.array([ax.get_xlim3d(), ax.get_ylim3d(), ax.get_zlim3d()])
    centre, radius = limits.mean(axis=1), 0.5 * np.max(limits[:, 1] - limits[:, 0])
    ax.set_xlim3d(centre[0] - radius, centre[0] + radius)
    ax.set_ylim3d(centre[1] - radius, centre[1] + radius)
    ax.set_zlim3d(centre[2] - radius, centre[2] + radius)
