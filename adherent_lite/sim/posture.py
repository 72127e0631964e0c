"""The standing posture s_bar_0 of the simulated iCub (thesis Fig. 4.4, t_1), shared by the PyBullet chapters.

Taught in book/06_push_recovery.ipynb (and the starting posture of the walking chapter).
"""

from __future__ import annotations

import numpy as np

from adherent_lite.robots import icub

POSTURAL = {
    "hip_pitch": 0.2283, "hip_roll": 0.0, "hip_yaw": 0.0, "knee": -0.55, "ankle_pitch": -0.3217, "ankle_roll": 0.0,
    "shoulder_pitch": -0.15, "shoulder_roll": 0.35, "shoulder_yaw": 0.0, "elbow": 0.55,
    "torso_pitch": 0.1, "torso_roll": 0.0, "torso_yaw": 0.0,
}
"""Postural reference s_bar_0 (rad) of the controlled joints, same for both sides (thesis Fig. 4.4, t_1).

The thesis shows it only as a picture. This one bends the knees by 0.55 rad; hip and ankle pitch were
solved (scipy least squares on the pinocchio model) so that, with the base upright, the soles are
flat and the CoM lies above the middle of the foot patches (tests/test_envs_push_recovery.py
checks both). Arms slightly abducted and bent, torso pitched forward by 0.1 rad.
"""


def postural_configuration(robot=None) -> np.ndarray:
    """s_bar_0 as a (32,) joint vector in ``robot.joint_names`` order (locked joints at 0)."""
    robot = robot or icub()
    s = robot.neutral_joints()
    for i in robot.joint_indices("controlled"):
        name = robot.joint_names[i]
        s[i] = POSTURAL[name.removeprefix("l_").removeprefix("r_")]
    return s
