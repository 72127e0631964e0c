"""The head features that parameterize crouching (thesis §6.3.2, Table 6.4).

Taught in ``book/10_crouching.ipynb`` (planned; ``adherent-lite chapters`` lists the chapters written so far).

Crouching is told apart from upright walking by two head quantities of the robot (§6.3.2):

    h = [ᴮx_hˣ, ᴵx_hᶻ]

- ᴮx_hˣ: the x coordinate of the ``head`` frame origin in the base frame B (``root_link``),
  ᴮx_h = ᴵR_Bᵀ (ᴵx_h − ᴵo_B). iCub v2.7's base x axis points backward, so the more negative,
  the further forward the head leans (Table 6.4's note);
- ᴵx_hᶻ: the height of the ``head`` frame origin in the inertial frame.

:func:`head_positions` gives ᴵx_h by forward kinematics (Eq. 1.2.18), :func:`head_features` the
(N, 2) h of every frame, and :func:`head_statistics` the Table 6.4 "retargeted data" comparison:
h averaged over the crouched and the upright walking frames of a trajectory, and the difference
upright − crouched (thesis, 20 s of forward walking: 0.1147 m for ᴮx_hˣ, 0.1500 m for ᴵx_hᶻ).

>>> import numpy as np
>>> from adherent_lite.robots import icub
>>> H = np.eye(4); H[2, 3] = 0.6
>>> head_features_of(H[None], head_positions_of(H[None], np.zeros((1, 32)), icub())).round(3).tolist()
[[-0.011, 0.842]]
"""

from __future__ import annotations

import numpy as np

from adherent_lite.checks import as_array

HEAD_FRAME = "head"
"""The robot frame whose origin the head features follow (iCub v2.7 ``head``, thesis §6.3.2)."""
TABLE_6_4_RETARGETED = {"crouched": (-0.1790, 0.7092), "upright": (-0.0643, 0.8592), "difference": (0.1147, 0.1500)}
"""Thesis Table 6.4 (left): (ᴮx_hˣ, ᴵx_hᶻ) in m over 20 s of retargeted forward walking."""


def head_positions_of(base_poses, joint_positions, robot=None) -> np.ndarray:
    """(N, 3) ᴵx_h, the world position of the ``head`` frame for base poses ᴵH_B (N, 4, 4) and joints (N, 32)."""
    from adherent_lite.kinematics import Kinematics
    from adherent_lite.robots import icub

    robot = robot or icub()
    H = as_array(base_poses, ("n", 4, 4), "base_poses")
    S = as_array(joint_positions, (H.shape[0], robot.n_joints), "joint_positions")
    kin = Kinematics.from_robot(robot)
    return np.array([kin.update(h, s).frame_pose(HEAD_FRAME)[:3, 3] for h, s in zip(H, S)]).reshape(-1, 3)


def head_features_of(base_poses, head_positions) -> np.ndarray:
    """(N, 2) h = [ᴮx_hˣ, ᴵx_hᶻ] from base poses ᴵH_B (N, 4, 4) and world head positions ᴵx_h (N, 3)."""
    H = as_array(base_poses, ("n", 4, 4), "base_poses")
    x_h = as_array(head_positions, (H.shape[0], 3), "head_positions")
    local_x = np.einsum("ni,ni->n", H[:, :3, 0], x_h - H[:, :3, 3])  # first row of ᴵR_Bᵀ (ᴵx_h − ᴵo_B)
    return np.stack([local_x, x_h[:, 2]], axis=1)


def head_positions(trajectory, robot=None) -> np.ndarray:
    """(N, 3) world head positions of a :class:`~adherent_lite.retarget.RetargetedTrajectory`."""
    _check(trajectory)
    return head_positions_of(trajectory.base_poses, trajectory.joint_positions, robot)


def head_features(trajectory, robot=None) -> np.ndarray:
    """(N, 2) h = [ᴮx_hˣ, ᴵx_hᶻ] of every frame of a retargeted trajectory (thesis §6.3.2)."""
    _check(trajectory)
    return head_features_of(trajectory.base_poses, head_positions(trajectory, robot))


def head_statistics(trajectory, crouched, walking=None, robot=None) -> dict:
    """The Table 6.4 comparison for one trajectory: mean h over its crouched and its upright frames.

    ``crouched`` (N,) bool marks the crouched frames (for a synthetic clip, its commanded crouch
    level above one half); ``walking`` (N,) bool, default all, restricts both means to frames of
    walking (Table 6.4 averages forward walking). Returns ``{"crouched": (x, z), "upright": (x, z),
    "difference": (x, z), "frames": (n_crouched, n_upright)}`` in m, difference = upright − crouched
    (positive when crouching leans the head forward and lowers it, as in Table 6.4).
    """
    _check(trajectory)
    return compare_head(head_features(trajectory, robot), crouched, walking)


def compare_head(h, crouched, walking=None) -> dict:
    """The Table 6.4 means of :func:`head_statistics` from per-frame h (N, 2) and the (N,) boolean
    masks ``crouched`` and ``walking`` (default all): for retargeted, generated or controlled motion."""
    h = as_array(h, ("n", 2), "h")
    n = h.shape[0]
    crouched = _mask(crouched, n, "crouched")
    walking = np.ones(n, bool) if walking is None else _mask(walking, n, "walking")
    groups = {"crouched": crouched & walking, "upright": ~crouched & walking}
    for name, rows in groups.items():
        if not rows.any():
            raise ValueError(f"the motion has no {name} walking frames: the comparison needs both")
    out = {name: tuple(float(v) for v in h[rows].mean(0)) for name, rows in groups.items()}
    out["difference"] = tuple(u - c for u, c in zip(out["upright"], out["crouched"]))
    out["frames"] = tuple(int(rows.sum()) for rows in groups.values())
    return out


def _mask(value, n: int, name: str) -> np.ndarray:
    value = np.asarray(value)
    if value.shape != (n,) or value.dtype != bool:
        raise ValueError(f"{name} must be a boolean array of shape ({n},) (one flag per frame); "
                         f"got {value.dtype} {value.shape}")
    return value


def _check(trajectory) -> None:
    from adherent_lite.retarget.trajectory import RetargetedTrajectory

    if not isinstance(trajectory, RetargetedTrajectory):
        raise TypeError(f"trajectory must be a RetargetedTrajectory; got {type(trajectory).__name__}")
