"""The iCub v2.7 humanoid (thesis §3.4), loaded from the ``icub-models`` package.

Taught in ``book/00_preface.ipynb``.

`icub()` returns an :class:`ICub` holding the pinocchio model with a free-flyer base, the joint
order used throughout the book, named joint groups, joint limits, the total mass, the rectangular
sole patches used for contact reasoning (thesis §5.3.1) and a PyBullet-ready copy of the URDF.

Joint order (``docs/architecture.md`` §3): ``joint_names`` is pinocchio's depth-first order of iCubGazeboV2_7, which is
also the ADHERENT order: left leg (6), right leg (6), torso (3), left arm (7), neck (3), right arm (7).

>>> robot = icub()
>>> len(robot.joint_names), round(robot.mass, 2)
(32, 33.06)
>>> robot.groups["controlled"][:3]
('l_hip_pitch', 'l_hip_roll', 'l_hip_yaw')
"""

from __future__ import annotations

import difflib
import functools
import hashlib
import os
import tempfile
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path
from typing import Iterable, Sequence

import numpy as np

from adherent_lite import checks
from adherent_lite.budget import cache_dir
from adherent_lite.urdf import pybullet_ready_urdf

MODEL_NAME = "iCubGazeboV2_7"
FOOT_FRAMES = {"left": "l_foot", "right": "r_foot"}
SOLE_FRAMES = {"left": "l_sole", "right": "r_sole"}

_PYBULLET_URDF_VERSION = b"lumped-v1"
_ARM_CONTROLLED = ("shoulder_pitch", "shoulder_roll", "shoulder_yaw", "elbow")


@dataclass(frozen=True)
class FootRectangle:
    """Rectangular contact patch of one sole, expressed in the sole frame (thesis §5.3.1).

    ``x_min..x_max`` (toe direction) and ``y_min..y_max`` bound the patch; ``z`` is the height of the
    patch's bottom face in the sole frame (the collision box of iCubGazeboV2_7 sits slightly below
    the ``*_sole`` frame origin).
    """

    foot: str
    frame: str
    x_min: float
    x_max: float
    y_min: float
    y_max: float
    z: float

    @property
    def length(self) -> float:
        return self.x_max - self.x_min

    @property
    def width(self) -> float:
        return self.y_max - self.y_min

    def corners(self) -> np.ndarray:
        """The four corners (4, 3) in the sole frame, counter-clockwise seen from above."""
        return np.array(
            [
                [self.x_max, self.y_max, self.z],
                [self.x_min, self.y_max, self.z],
                [self.x_min, self.y_min, self.z],
                [self.x_max, self.y_min, self.z],
            ]
        )


def _closest(name: str, choices: Iterable[str]) -> str:
    close = difflib.get_close_matches(name, list(choices), n=4, cutoff=0.5)
    return f"; did you mean {', '.join(repr(c) for c in close)}?" if close else ""


class ICub:
    """iCub v2.7: pinocchio model (free-flyer base) plus the bookkeeping the chapters share.

    Build it with :func:`icub` (cached), not directly.
    """

    def __init__(self, urdf_path: str | os.PathLike, package_dir: str | os.PathLike):
        import pinocchio as pin

        self.urdf_path = str(urdf_path)
        self.package_dir = str(package_dir)
        self.model = pin.buildModelFromUrdf(self.urdf_path, pin.JointModelFreeFlyer())
        names = tuple(self.model.names[i] for i in range(2, self.model.njoints))
        if any(self.model.joints[i].nq != 1 for i in range(2, self.model.njoints)):
            raise RuntimeError(f"{MODEL_NAME}: expected only 1-DoF joints after the free flyer")
        self.joint_names: tuple[str, ...] = names
        self.n_joints = len(names)
        self._joint_index = {n: i for i, n in enumerate(names)}
        self._frame_names = [f.name for f in self.model.frames]
        self.lower_limits = np.array(self.model.lowerPositionLimit[7:], dtype=float)
        self.upper_limits = np.array(self.model.upperPositionLimit[7:], dtype=float)
        self.mass = float(sum(inertia.mass for inertia in self.model.inertias))
        self.groups = self._make_groups()
        self._sole_rectangles = {foot: self._measure_sole(foot) for foot in SOLE_FRAMES}

    # --- names -------------------------------------------------------------------------------
    def _make_groups(self) -> dict[str, tuple[str, ...]]:
        def pick(pred) -> tuple[str, ...]:
            return tuple(n for n in self.joint_names if pred(n))

        groups = {
            "left_leg": pick(lambda n: n.startswith("l_") and ("hip" in n or "knee" in n or "ankle" in n)),
            "right_leg": pick(lambda n: n.startswith("r_") and ("hip" in n or "knee" in n or "ankle" in n)),
            "torso": pick(lambda n: n.startswith("torso_")),
            "left_arm": pick(lambda n: n.startswith("l_") and ("shoulder" in n or "elbow" in n or "wrist" in n)),
            "right_arm": pick(lambda n: n.startswith("r_") and ("shoulder" in n or "elbow" in n or "wrist" in n)),
            "neck": pick(lambda n: n.startswith("neck_")),
        }
        groups["legs"] = groups["left_leg"] + groups["right_leg"]
        groups["arms"] = groups["left_arm"] + groups["right_arm"]
        # The 23 joints driven by the push-recovery policy and the walking controller (thesis §4.2.1).
        groups["controlled"] = pick(
            lambda n: n in groups["legs"] or n in groups["torso"] or n[2:] in _ARM_CONTROLLED
        )
        sizes = {k: len(v) for k, v in groups.items()}
        expected = {"left_leg": 6, "right_leg": 6, "torso": 3, "left_arm": 7, "right_arm": 7, "neck": 3,
                    "legs": 12, "arms": 14, "controlled": 23}
        if sizes != expected:
            raise RuntimeError(f"{MODEL_NAME}: unexpected joint groups {sizes}")
        return groups

    def joint_index(self, name: str) -> int:
        """Index of joint ``name`` in ``joint_names`` (ValueError for an unknown name)."""
        if not isinstance(name, str):
            raise TypeError(f"joint name must be a string; got {type(name).__name__}")
        try:
            return self._joint_index[name]
        except KeyError:
            raise ValueError(f"unknown joint {name!r} for {MODEL_NAME}{_closest(name, self.joint_names)}") from None

    def joint_indices(self, names: Sequence[str] | str) -> np.ndarray:
        """Indices of several joints (or of a group name such as ``"controlled"``)."""
        if isinstance(names, str):
            if names not in self.groups:
                raise ValueError(f"unknown joint group {names!r}; known groups: {sorted(self.groups)}")
            names = self.groups[names]
        return np.array([self.joint_index(n) for n in names], dtype=int)

    def frame_id(self, name: str) -> int:
        """pinocchio frame id of ``name`` (ValueError, with close matches, for an unknown name)."""
        self.check_frame(name)
        return int(self.model.getFrameId(name))

    def check_frame(self, name: str) -> str:
        """Return ``name`` if it is a frame of the model, else raise ValueError."""
        if not isinstance(name, str):
            raise TypeError(f"frame name must be a string; got {type(name).__name__}")
        if name not in self._frame_names:
            raise ValueError(f"unknown frame {name!r} for {MODEL_NAME}{_closest(name, self._frame_names)}")
        return name

    @property
    def frame_names(self) -> tuple[str, ...]:
        return tuple(self._frame_names)

    def new_data(self):
        """A fresh ``pinocchio.Data`` for :attr:`model`."""
        return self.model.createData()

    # --- configurations ----------------------------------------------------------------------
    def check_joints(self, s, name: str = "s") -> np.ndarray:
        """Validate a joint vector of shape (32,) in ``joint_names`` order."""
        return checks.as_array(s, (self.n_joints,), name)

    def neutral_joints(self) -> np.ndarray:
        """All joints at zero (iCub's zero pose: straight legs, arms down)."""
        return np.zeros(self.n_joints)

    def random_joints(self, seed: int | np.random.Generator) -> np.ndarray:
        """Joint positions drawn uniformly within the joint limits (same int seed, same joints)."""
        return checks.as_rng(seed).uniform(self.lower_limits, self.upper_limits)

    def q_pin(self, H_base, s) -> np.ndarray:
        """pinocchio configuration ``[p, quaternion (x, y, z, w), s]`` (39,) from ᴵH_B and s."""
        from adherent_lite.kinematics import pinocchio_configuration

        return pinocchio_configuration(H_base, self.check_joints(s))

    # --- feet --------------------------------------------------------------------------------
    def _measure_sole(self, foot: str) -> FootRectangle:
        """Read the foot collision box from the URDF and express its bottom face in the sole frame."""
        foot_frame, sole_frame = FOOT_FRAMES[foot], SOLE_FRAMES[foot]
        link = ET.parse(self.urdf_path).getroot().find(f"link[@name='{foot_frame}']")
        box = None if link is None else link.find("collision/geometry/box")
        if box is None:
            raise RuntimeError(f"{MODEL_NAME}: link {foot_frame!r} has no collision box")
        size = np.array([float(v) for v in box.get("size").split()])
        origin = link.find("collision/origin")
        xyz = np.array([float(v) for v in origin.get("xyz", "0 0 0").split()])
        rpy = np.array([float(v) for v in origin.get("rpy", "0 0 0").split()])
        if np.any(np.abs(rpy) > 1e-12):
            raise RuntimeError(f"{MODEL_NAME}: rotated foot collision boxes are not supported")
        # The foot link frame and the sole frame are fixed to the same body: compose their placements.
        frames = self.model.frames
        H_joint_foot = frames[self.frame_id(foot_frame)].placement
        H_joint_sole = frames[self.frame_id(sole_frame)].placement
        H_sole_foot = (H_joint_sole.inverse() * H_joint_foot).homogeneous
        signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])
        corners_foot = xyz + 0.5 * signs * size
        corners_sole = corners_foot @ H_sole_foot[:3, :3].T + H_sole_foot[:3, 3]
        if abs(abs(H_sole_foot[2, 2]) - 1.0) > 1e-9:
            raise RuntimeError(f"{MODEL_NAME}: {sole_frame} z axis is not aligned with the foot box")
        lo, hi = corners_sole.min(axis=0), corners_sole.max(axis=0)
        return FootRectangle(foot, sole_frame, float(lo[0]), float(hi[0]), float(lo[1]), float(hi[1]), float(lo[2]))

    def sole_rectangle(self, foot: str) -> FootRectangle:
        """Contact rectangle of the ``"left"`` or ``"right"`` sole, in its ``*_sole`` frame."""
        if foot not in self._sole_rectangles:
            raise ValueError(f"foot must be 'left' or 'right'; got {foot!r}")
        return self._sole_rectangles[foot]

    # --- files -------------------------------------------------------------------------------
    def pybullet_urdf(self) -> str:
        """Path of a PyBullet-ready URDF (``docs/architecture.md`` §4), written once to the cache directory.

        See :mod:`adherent_lite.urdf`: frame links get explicit zero inertias (PyBullet would give
        them 1 kg each) and fixed joints are lumped with the parallel-axis theorem (PyBullet's own
        ``URDF_MERGE_FIXED_LINKS`` misplaces merged centres of mass). Load it with
        ``p.URDF_USE_INERTIA_FROM_FILE`` and no merge flag: PyBullet then has the 32 revolute joints
        (in URDF order: map them by name) and every link's mass, CoM and inertia equal pinocchio's
        (checked in tests/test_robots.py).
        """
        source = Path(self.urdf_path).read_bytes()
        # The digest covers the source URDF, the mesh folder and the processing version, so a cached
        # file from an older processing is never reused.
        digest = hashlib.sha256(source + self.package_dir.encode() + _PYBULLET_URDF_VERSION).hexdigest()[:12]
        out = cache_dir(f"{MODEL_NAME}_pybullet_{digest}.urdf")
        if not out.exists():
            text = pybullet_ready_urdf(source.decode(), self.package_dir)
            out.parent.mkdir(parents=True, exist_ok=True)
            fd, tmp = tempfile.mkstemp(dir=out.parent, suffix=".urdf.tmp")
            with os.fdopen(fd, "w") as fh:
                fh.write(text)
            os.replace(tmp, out)  # atomic: concurrent writers never see a half-written file
        return str(out)


@functools.lru_cache(maxsize=None)
def icub() -> ICub:
    """The iCub v2.7 robot (``iCubGazeboV2_7`` from icub-models), built once per process."""
    import icub_models

    urdf = Path(icub_models.get_model_file(MODEL_NAME))
    # urdf = <share>/iCub/robots/iCubGazeboV2_7/model.urdf and meshes are package://iCub/meshes/...
    package_dir = urdf.parents[3]
    return ICub(urdf, package_dir)
