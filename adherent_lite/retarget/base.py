"""Base motion of the retargeted robot: the kinematically feasible base of thesis §5.3.1 (Eq. 5.3.1)
and, for comparison, the plain WBGR base that copies the human pelvis.

Taught in ``book/07_mocap_and_retargeting.ipynb``.

WBGR gives joint angles and the base *orientation*; copying the human pelvis *position* as well
makes the robot glide: the human legs are longer than iCub's, so the base advances faster than the
robot's own steps allow and the stance feet slide (the swaying effect of §5.3). The feasible base
instead assumes one contact at all times, on a sole modelled as a rectangle (``robot.sole_rectangle``,
derived from the model's collision boxes): at every frame

1. the contact point is the lowest of the 8 sole-rectangle vertices (in the configuration with the
   new joints and base orientation and the previous base position);
2. while it stays the same vertex it is held fixed, ᴵp_c = const;
3. the base position follows by forward kinematics, Eq. (5.3.1): ᴵp_B = ᴵp_c + ᴵR_C[F] ᶜ⁽ᶠ⁾p_B,
   where C[F] has its origin at the contact and the orientation of the support foot F, and
   ᶜ⁽ᶠ⁾p_B = ᴵR_Fᵀ (ᴵp_B − ᴵp_c) is the base position seen from the contact. Their product is just
   ᴵp_c + (ᴵp_B − ᴵp_c) computed in the current configuration.

When another vertex becomes the lowest (by more than ``switch_tolerance``) it becomes the contact,
placed on the ground (z = 0) below where it is after the base has moved with the old contact: the
base does not jump horizontally, only by the (tiny) height difference. (The ADHERENT code locates the
new vertex with the *previous* frame's base position, which makes the base stand still for one frame
at every switch; here the old contact carries the base through the switching frame.)
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from adherent_lite import checks, rigid
from adherent_lite.kinematics import Kinematics

FEET = ("left", "right")


@dataclass(frozen=True)
class BaseMotion:
    """Base positions (N, 3) with the contact bookkeeping of §5.3.1.

    ``support_vertex`` (N,) in 0..7 (0–3 the left sole's corners as ``sole_rectangle("left").corners()``,
    4–7 the right's), ``support_foot`` (N,) "left"/"right", ``contact_points`` (N, 3) the contact's
    world position held by the method (the feasible base) or measured (the WBGR base).
    """

    positions: np.ndarray
    support_vertex: np.ndarray
    support_foot: np.ndarray
    contact_points: np.ndarray


def sole_vertices(robot) -> np.ndarray:
    """(2, 4, 3) corners of the left and right sole rectangles, each in its ``*_sole`` frame."""
    return np.array([robot.sole_rectangle(foot).corners() for foot in FEET])


class SoleKinematics:
    """World positions of the 8 sole vertices relative to the base origin, by forward kinematics.

    ``kinematics`` (:class:`adherent_lite.kinematics.Kinematics`) keeps the base at the identity and
    holds the joints of the last call: its frame poses are relative to the base (ᴮH_F); vertices are
    turned into world axes with the base orientation (ᴵp − ᴵp_B = ᴵR_B ᴮp).

    ``frames``: more frames whose base-relative poses the same forward-kinematics pass reads out;
    after each :meth:`relative_vertices`, ``poses`` (2 + len(frames), 4, 4) holds ᴮH_F of the two
    sole frames, then of ``frames`` (the MANN generator's chest and head: no second lookup).
    """

    def __init__(self, robot, frames=()):
        self.kinematics = Kinematics.from_robot(robot).update(np.eye(4), robot.neutral_joints())
        self.frames = tuple(robot.sole_rectangle(foot).frame for foot in FEET)
        self.extra_frames = tuple(robot.check_frame(f) for f in frames)
        self.corners = sole_vertices(robot)
        self._read = self.frames + self.extra_frames
        self.poses = None

    def relative_vertices(self, R_base, s) -> np.ndarray:
        """(8, 3) vertex positions minus the base position, world axes, for base orientation R_base."""
        H = self.poses = self.kinematics.update_joints(s).frame_poses(self._read)
        soles = H[:2]  # corners @ ᴮR_F^T + ᴮp_F, both feet in one stacked product
        relative = (np.matmul(self.corners, soles[:, :3, :3].transpose(0, 2, 1)) + soles[:, None, :3, 3]).reshape(8, 3)
        return relative @ np.asarray(R_base).T


def _check_inputs(robot, base_rotations, joint_positions) -> tuple[np.ndarray, np.ndarray]:
    R = checks.as_array(base_rotations, ("N", 3, 3), "base_rotations")
    s = checks.as_array(joint_positions, (R.shape[0], robot.n_joints), "joint_positions")
    for k in (0, R.shape[0] - 1):
        rigid.as_rotation(R[k], f"base_rotations[{k}]", tol=1e-5)
    return R, s


class FeasibleBase:
    """The kinematically feasible base of Eq. (5.3.1) one frame at a time (module docstring).

    :func:`feasible_base` runs it over a whole trajectory; the MANN generator steps it as it
    predicts each new configuration. ``start`` places the first frame (lowest vertex on the ground,
    base at ``initial_xy``); each ``step`` holds the contact vertex and returns the base position.
    No input validation here (the callers check their arrays once). ``frames``: see
    :class:`SoleKinematics` (their poses end up in ``kinematics.poses``).

    Attributes after each call: ``vertex`` (0..7), ``contact`` (3,) and ``foot`` ("left"/"right").
    """

    def __init__(self, robot, switch_tolerance: float = 1e-4, frames=()):
        self.kinematics = SoleKinematics(robot, frames)
        self.switch_tolerance = checks.as_positive(switch_tolerance, "switch_tolerance", allow_zero=True)
        self.vertex, self.contact = -1, np.zeros(3)

    @property
    def foot(self) -> str:
        return FEET[self.vertex // 4]

    def start(self, R_base, s, initial_xy=(0.0, 0.0)) -> np.ndarray:
        """Base position of the first frame: at ``initial_xy``, lowest sole vertex on the ground."""
        rel = self.kinematics.relative_vertices(R_base, s)
        self.vertex = int(np.argmin(rel[:, 2]))
        base = np.array([initial_xy[0], initial_xy[1], -rel[self.vertex, 2]])
        self.contact = base + rel[self.vertex]
        return base

    def step(self, R_base, s) -> np.ndarray:
        """Base position of the next frame, holding the contact (or switching to a lower vertex)."""
        rel = self.kinematics.relative_vertices(R_base, s)
        v = self.vertex
        base = self.contact - rel[v]  # Eq. (5.3.1) with the contact held fixed
        lowest = int(np.argmin(rel[:, 2]))
        if lowest != v and rel[lowest, 2] < rel[v, 2] - self.switch_tolerance:
            # the new contact is where that vertex is now, put on the ground
            self.contact = base + rel[lowest]
            self.contact[2] = 0.0
            self.vertex = lowest
            base = self.contact - rel[lowest]
        return base


def feasible_base(robot, base_rotations, joint_positions, initial_xy=(0.0, 0.0),
                  switch_tolerance: float = 1e-4) -> BaseMotion:
    """The kinematically feasible base positions of thesis Eq. (5.3.1) (see the module docstring).

    ``initial_xy`` places the base horizontally at the first frame, whose lowest vertex is put on
    the ground. A new lowest vertex takes over only when it is lower than the current contact by more
    than ``switch_tolerance`` metres (this avoids chattering among the coplanar corners of a flat sole).
    """
    R, s = _check_inputs(robot, base_rotations, joint_positions)
    initial_xy = checks.as_array(initial_xy, (2,), "initial_xy")
    stepper = FeasibleBase(robot, switch_tolerance)
    N = R.shape[0]
    positions = np.zeros((N, 3))
    support = np.zeros(N, dtype=int)
    contacts = np.zeros((N, 3))
    for k in range(N):
        positions[k] = stepper.start(R[0], s[0], initial_xy) if k == 0 else stepper.step(R[k], s[k])
        support[k], contacts[k] = stepper.vertex, stepper.contact
    return BaseMotion(positions, support, np.where(support < 4, "left", "right"), contacts)


def wbgr_base(robot, pelvis_positions, base_rotations, joint_positions, initial_xy=None) -> BaseMotion:
    """The plain WBGR base: the robot base follows the human pelvis position (thesis §5.3).

    The human pelvis is offset by one constant vector so that at the first frame the base sits at
    ``initial_xy`` (default: the pelvis' own) with the lowest sole vertex on the ground, as the
    feasible base starts; after that it moves exactly like the human's. The support vertex is the
    lowest one at each frame (no hysteresis), and ``contact_points`` is where it actually is.
    """
    R, s = _check_inputs(robot, base_rotations, joint_positions)
    P = checks.as_array(pelvis_positions, (R.shape[0], 3), "pelvis_positions")
    kin = SoleKinematics(robot)
    rel = np.array([kin.relative_vertices(R[k], s[k]) for k in range(R.shape[0])])
    xy0 = P[0, :2] if initial_xy is None else checks.as_array(initial_xy, (2,), "initial_xy")
    start = np.array([xy0[0], xy0[1], -rel[0, :, 2].min()])
    positions = P + (start - P[0])
    support = np.argmin(rel[:, :, 2], axis=1)
    contacts = positions + rel[np.arange(R.shape[0]), support]
    return BaseMotion(positions, support, np.where(support < 4, "left", "right"), contacts)
