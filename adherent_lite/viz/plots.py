"""Matplotlib pictures of the robot (the headless fallback of the meshcat scenes).

Taught in ``book/00_preface.ipynb`` (and used by 02, 06 and 07).
"""

from __future__ import annotations

import functools

import numpy as np

END_FRAMES = ("l_sole", "r_sole", "l_hand", "r_hand", "head")


@functools.lru_cache(maxsize=8)
def _tree(robot):
    from adherent_lite.multibody import KinematicTree

    return KinematicTree.from_robot(robot)


def plot_robot_skeleton(ax, robot, H_base, s, color="tab:blue", feet: bool = True, label: str | None = None):
    """Draw a stick figure of ``robot`` on a 3D matplotlib axis, with the sole rectangles.

    Segments join each link origin to its parent's, plus the end frames (soles, hands, head), as
    given by :meth:`adherent_lite.multibody.KinematicTree.skeleton_segments`.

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
    tree = _tree(robot)
    for k, (a, b) in enumerate(tree.skeleton_segments(H_base, s, frames=END_FRAMES)):
        ax.plot(*np.stack([a, b]).T, color=color, lw=2, marker="o", ms=2, label=label if k == 0 else None)
    if feet:
        for foot in ("left", "right"):
            rect = robot.sole_rectangle(foot)
            H = tree.forward_kinematics(H_base, s, rect.frame)
            corners = rect.corners() @ H[:3, :3].T + H[:3, 3]
            ax.plot(*np.vstack([corners, corners[:1]]).T, color="k", lw=1)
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
