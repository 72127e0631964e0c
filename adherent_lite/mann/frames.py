"""The frames the MANN generator makes (:mod:`adherent_lite.mann.generator`): one
:class:`GeneratorState` per 60 Hz frame, the base orientation the generator gives iCub v2.7 (upright,
yaw only, §5.4.1), and a run of frames as a :class:`~adherent_lite.retarget.RetargetedTrajectory`.

Taught in ``book/08_mann.ipynb``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from adherent_lite.mann.features import FPS
from adherent_lite.retarget.trajectory import RetargetedTrajectory

BASE_UPRIGHT = np.diag([-1.0, -1.0, 1.0])
"""ᴵR_B at zero yaw: ``root_link``'s frontal −x along world +x, z up."""


@dataclass(frozen=True)
class GeneratorState:
    """One generated frame: ``time`` [s], ``base_pose`` (4, 4) ᴵH_B, ``joint_positions`` and
    ``joint_velocities`` (32,) (the network's s_i, ṡ_i), ``support_foot`` / ``support_vertex`` /
    ``contact_point`` of §5.3.1, ``blending`` θ_i (K,) (NaN for the initial frame, which no prediction made), ``facing_direction`` (2,) in the world,
    ``stopped`` (the stop detection fired), ``future`` (6, 2) the blended future ground positions
    of the input, in the world frame; ``head`` (3,) the world position of the ``head`` frame and
    ``crouch`` the button (False for a model without head features)."""

    time: float
    base_pose: np.ndarray
    joint_positions: np.ndarray
    joint_velocities: np.ndarray
    support_foot: str
    support_vertex: int
    contact_point: np.ndarray
    blending: np.ndarray
    facing_direction: np.ndarray
    stopped: bool
    future: np.ndarray
    head: np.ndarray
    crouch: bool


def base_rotation(yaw: float) -> np.ndarray:
    """ᴵR_B = R_z(yaw) BASE_UPRIGHT, written out (BASE_UPRIGHT only flips the signs of two columns)."""
    c, s = np.cos(yaw), np.sin(yaw)
    return np.array([[-c, s, 0.0], [-s, -c, 0.0], [0.0, 0.0, 1.0]])


def pose(R, position) -> np.ndarray:
    """The homogeneous transform (4, 4) of rotation R (3, 3) and position (3,)."""
    H = np.eye(4)
    H[:3, :3], H[:3, 3] = R, position
    return H


def frames_trajectory(frames, inputs, joint_names) -> RetargetedTrajectory:
    """``frames`` (GeneratorState s, the initial one first) and the joystick ``inputs`` (one
    (motion, facing) pair per frame) as a 60 Hz RetargetedTrajectory: joint velocities the network's
    ṡ, ``orientation_errors`` zeros (no human target), ``metadata`` the blending coefficients,
    joystick inputs, stop flags, crouch button and head positions."""
    n = len(frames)
    stack = lambda name: np.array([getattr(f, name) for f in frames])
    return RetargetedTrajectory(
        t=np.arange(n) * (1.0 / FPS), base_poses=stack("base_pose"), joint_positions=stack("joint_positions"),
        joint_velocities=stack("joint_velocities"), support_foot=stack("support_foot"),
        support_vertex=stack("support_vertex"), contact_points=stack("contact_point"),
        orientation_errors=np.zeros((n, 12)), joint_names=joint_names, base_method="feasible",
        source="MANN trajectory generator",
        metadata={"blending": stack("blending"), "stopped": stack("stopped"),
                  "motion_direction": np.array([m for m, _ in inputs]),
                  "facing_direction": np.array([d for _, d in inputs]),
                  "crouch": stack("crouch"), "head_positions": stack("head")})
