"""Pictures for the retargeting chapter: the human–robot correspondences (thesis Fig. 5.1 analogue).

Taught in ``book/07_mocap_and_retargeting.ipynb``.
"""

from __future__ import annotations

import numpy as np

from adherent_lite.mocap.plots import draw_triad, plot_human
from adherent_lite.retarget.wbgr import CORRESPONDENCES, ROBOT_REFERENCE_BASE_YAW, WBGR_SEGMENTS


def plot_correspondences(motion, robot, frame: int = 0, s=None):
    """Human (left) and iCub (right) in the N-pose with the 13 WBGR frames numbered alike (Fig. 5.1).

    The robot is drawn at ``s`` (default zeros) with its base turned to face +x like the human.
    Returns the matplotlib figure.
    """
    import matplotlib.pyplot as plt

    from adherent_lite.kinematics import Kinematics
    from adherent_lite.viz import plot_robot_skeleton

    fig = plt.figure(figsize=(11, 6))
    ax_h = fig.add_subplot(1, 2, 1, projection="3d")
    plot_human(ax_h, motion, frame)
    ax_h.set_title("human (synthetic skeleton, N-pose)")
    ax_r = fig.add_subplot(1, 2, 2, projection="3d")
    H = np.eye(4)
    c, sn = np.cos(ROBOT_REFERENCE_BASE_YAW), np.sin(ROBOT_REFERENCE_BASE_YAW)
    H[:3, :3] = [[c, -sn, 0], [sn, c, 0], [0, 0, 1]]
    H[2, 3] = 0.63
    s = robot.neutral_joints() if s is None else robot.check_joints(s)
    plot_robot_skeleton(ax_r, robot, H, s, color="0.3")
    poses = Kinematics.from_robot(robot).update(H, s).frame_poses([CORRESPONDENCES[seg] for seg in WBGR_SEGMENTS])
    for i, H_link in enumerate(poses, start=1):
        draw_triad(ax_r, H_link[:3, 3], H_link[:3, :3], length=0.05, label=str(i))
    ax_r.set_title("iCub v2.7 (N-pose, base turned by π)")
    for ax in (ax_h, ax_r):
        ax.view_init(elev=10, azim=-60)
    return fig
