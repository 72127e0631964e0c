"""Human skeletons: rest poses, the reference N-pose of WBGR, and the book's synthetic skeleton (thesis §5.1.1).

Taught in ``book/07_mocap_and_retargeting.ipynb``. WBGR's calibration compares human and robot in a
common reference posture (thesis Fig. 5.1); :func:`reference_orientations` gives the world
orientations of the 13 WBGR segments (named by :mod:`adherent_lite.mocap.segments`, re-exported
here) in that posture for any skeleton with a rest pose.

The book's synthetic skeleton (:class:`SyntheticSkeleton`) uses the Xsens MVN segment names of the
ADHERENT dataset (``Pelvis``, ``T8``, ``LeftUpperLeg``...), so it and the ADHERENT logs share one map.

>>> sorted(reference_orientations(SyntheticSkeleton().rest_motion()))[:3]
['Head', 'LeftFoot', 'LeftForeArm']
"""

from __future__ import annotations

import numpy as np

from adherent_lite.checks import as_real
from adherent_lite.mocap.motion import HumanMotion
from adherent_lite.mocap.segments import SEGMENT_MAPS, WBGR_SEGMENTS, detect_segment_map, require_segment_map

__all__ = ["WBGR_SEGMENTS", "SEGMENT_MAPS", "detect_segment_map", "require_segment_map", "rest_positions",
           "reference_orientations", "SyntheticSkeleton"]

# The segment whose origin ends each WBGR bone (used to find the bone direction in the rest pose).
_DISTAL = {
    "T8": "Head", "LeftUpperLeg": "LeftLowerLeg", "LeftLowerLeg": "LeftFoot",
    "RightUpperLeg": "RightLowerLeg", "RightLowerLeg": "RightFoot",
    "LeftUpperArm": "LeftForeArm", "RightUpperArm": "RightForeArm",
}
# Direction of each bone in the reference N-pose (world, Z up, x forward): "up", "down" or "forward".
_CANONICAL = {
    "T8": "up", "Head": "up", "LeftUpperLeg": "down", "LeftLowerLeg": "down", "RightUpperLeg": "down",
    "RightLowerLeg": "down", "LeftUpperArm": "down", "LeftForeArm": "down", "RightUpperArm": "down",
    "RightForeArm": "down", "LeftFoot": "forward", "RightFoot": "forward",
}


def _rotation_between(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The smallest rotation taking direction ``a`` onto direction ``b``."""
    from adherent_lite.rigid import exp_so3

    a = a / np.linalg.norm(a)
    b = b / np.linalg.norm(b)
    axis = np.cross(a, b)
    s, c = np.linalg.norm(axis), float(a @ b)
    if s < 1e-12:
        if c > 0:
            return np.eye(3)
        perp = np.cross(a, [1.0, 0.0, 0.0] if abs(a[0]) < 0.9 else [0.0, 1.0, 0.0])
        return exp_so3(np.pi * perp / np.linalg.norm(perp))
    return exp_so3(np.arctan2(s, c) * axis / s)


def rest_positions(motion) -> np.ndarray:
    """(J, 3) segment origins in the rest pose (offsets chained; world axes, metres)."""
    if not np.all(np.isfinite(motion.offsets)):
        raise ValueError("the motion has no skeleton offsets (e.g. an ADHERENT log); it has no rest pose")
    out = np.zeros((motion.n_segments, 3))
    for j, p in enumerate(motion.parents):
        out[j] = motion.offsets[j] + (out[p] if p >= 0 else 0.0)
    return out


def reference_orientations(motion) -> dict[str, np.ndarray]:
    """World orientations of the 13 WBGR segments in the reference N-pose (thesis §5.1.1).

    WBGR's calibration compares human and robot in a common reference posture. BVH rest poses
    (all channels zero) have every segment frame aligned with the world, but their bones need not
    hang straight: CMU's ASF-derived skeletons spread the thighs by about 20°. The reference pose
    here is the N-pose: standing, legs and arms vertical, feet pointing forward, facing +x. Each
    segment's reference orientation is the smallest rotation that turns its rest-pose bone (from
    its origin to the next segment of the chain) to that canonical direction; the feet are only
    turned about the vertical. For our synthetic skeleton every rotation is the identity. A motion
    without a skeleton (ADHERENT logs: Xsens segment frames are world-aligned in the N-pose by
    construction) gets identities.
    """
    mapping = require_segment_map(motion)
    if not np.all(np.isfinite(motion.offsets)):
        return {seg: np.eye(3) for seg in WBGR_SEGMENTS}
    rest = rest_positions(motion)
    children = {j: [k for k in range(motion.n_segments) if motion.parents[k] == j] for j in range(motion.n_segments)}
    out = {"Pelvis": np.eye(3)}
    for seg in WBGR_SEGMENTS[1:]:
        j = motion.names.index(mapping[seg])
        if seg in _DISTAL:
            distal = motion.names.index(mapping[_DISTAL[seg]])
        else:  # the first descendant away from the segment origin (hand, toe, head top)
            distal, frontier = None, list(children[j])
            while frontier and distal is None:
                k = frontier.pop(0)
                if np.linalg.norm(rest[k] - rest[j]) > 1e-6:
                    distal = k
                frontier += children[k]
        if distal is None:
            out[seg] = np.eye(3)
            continue
        bone = rest[distal] - rest[j]
        kind = _CANONICAL[seg]
        if kind == "forward":
            flat = np.array([bone[0], bone[1], 0.0])
            out[seg] = _rotation_between(flat, np.array([1.0, 0.0, 0.0])) if np.linalg.norm(flat) > 1e-9 else np.eye(3)
        else:
            out[seg] = _rotation_between(bone, np.array([0.0, 0.0, 1.0 if kind == "up" else -1.0]))
    return out


# -------------------------------------------------------------------------------------------------
# the synthetic skeleton
# -------------------------------------------------------------------------------------------------

# (name, parent, offset in metres for a 1.75 m subject, world axes: x forward, y left, z up)
_SYNTH_BONES = (
    ("Pelvis", None, (0.0, 0.0, 0.0)),
    ("L5", "Pelvis", (-0.01, 0.0, 0.09)),
    ("L3", "L5", (0.0, 0.0, 0.10)),
    ("T12", "L3", (0.0, 0.0, 0.10)),
    ("T8", "T12", (0.0, 0.0, 0.10)),
    ("Neck", "T8", (0.0, 0.0, 0.20)),
    ("Head", "Neck", (0.0, 0.0, 0.10)),
    ("Head_End", "Head", (0.0, 0.0, 0.14)),
    ("RightShoulder", "T8", (0.0, -0.03, 0.14)),
    ("RightUpperArm", "RightShoulder", (0.0, -0.15, 0.0)),
    ("RightForeArm", "RightUpperArm", (0.0, 0.0, -0.30)),
    ("RightHand", "RightForeArm", (0.0, 0.0, -0.26)),
    ("RightHand_End", "RightHand", (0.0, 0.0, -0.18)),
    ("LeftShoulder", "T8", (0.0, 0.03, 0.14)),
    ("LeftUpperArm", "LeftShoulder", (0.0, 0.15, 0.0)),
    ("LeftForeArm", "LeftUpperArm", (0.0, 0.0, -0.30)),
    ("LeftHand", "LeftForeArm", (0.0, 0.0, -0.26)),
    ("LeftHand_End", "LeftHand", (0.0, 0.0, -0.18)),
    ("RightUpperLeg", "Pelvis", (0.0, -0.09, 0.0)),
    ("RightLowerLeg", "RightUpperLeg", (0.0, 0.0, -0.42)),
    ("RightFoot", "RightLowerLeg", (0.0, 0.0, -0.42)),
    ("RightToe", "RightFoot", (0.145, 0.0, -0.055)),
    ("RightToe_End", "RightToe", (0.06, 0.0, -0.02)),
    ("LeftUpperLeg", "Pelvis", (0.0, 0.09, 0.0)),
    ("LeftLowerLeg", "LeftUpperLeg", (0.0, 0.0, -0.42)),
    ("LeftFoot", "LeftLowerLeg", (0.0, 0.0, -0.42)),
    ("LeftToe", "LeftFoot", (0.145, 0.0, -0.055)),
    ("LeftToe_End", "LeftToe", (0.06, 0.0, -0.02)),
)
SYNTH_REFERENCE_HEIGHT = 1.75
"""Standing height (floor to head top) of the synthetic skeleton at scale 1, metres."""
SYNTH_ANKLE_HEIGHT = 0.08
"""Ankle joint above the sole at scale 1, metres (the heel is 0.05 m behind the ankle)."""
SYNTH_HEEL_BACK = 0.05


class SyntheticSkeleton:
    """The book's human model: 23 Xsens-named segments (+5 end sites), all frames world-aligned in
    its N-pose rest pose (standing, arms down, facing +x). Lengths scale with ``height``.

    >>> sk = SyntheticSkeleton(1.75)
    >>> round(sk.standing_pelvis_height, 3), round(sk.height, 3)
    (0.92, 1.75)
    """

    def __init__(self, height: float = SYNTH_REFERENCE_HEIGHT):
        height = as_real(height, "height (m)", 1.2, 2.2)
        k = height / SYNTH_REFERENCE_HEIGHT
        self.scale = k
        self.names = tuple(b[0] for b in _SYNTH_BONES)
        self.parents = np.array([-1 if b[1] is None else self.names.index(b[1]) for b in _SYNTH_BONES])
        self.offsets = k * np.array([b[2] for b in _SYNTH_BONES], dtype=float)
        self.is_end_site = np.array([n.endswith("_End") for n in self.names])
        self.ankle_height = k * SYNTH_ANKLE_HEIGHT
        self.heel_back = k * SYNTH_HEEL_BACK
        self.thigh = float(-self.offsets[self.names.index("LeftLowerLeg"), 2])
        self.shank = float(-self.offsets[self.names.index("LeftFoot"), 2])
        self.hip_half_width = float(self.offsets[self.names.index("LeftUpperLeg"), 1])
        self.standing_pelvis_height = self.ankle_height + self.thigh + self.shank
        self.height = self.standing_pelvis_height + float(self._rest()[self.names.index("Head_End"), 2])

    def index(self, name: str) -> int:
        if name not in self.names:
            raise ValueError(f"unknown synthetic segment {name!r}")
        return self.names.index(name)

    def _rest(self) -> np.ndarray:
        out = np.zeros((len(self.names), 3))
        for j, p in enumerate(self.parents):
            out[j] = self.offsets[j] + (out[p] if p >= 0 else 0.0)
        return out

    def rest_positions(self) -> np.ndarray:
        """(J, 3) N-pose segment origins with the soles on the floor (z = 0)."""
        return self._rest() + np.array([0.0, 0.0, self.standing_pelvis_height])

    def rest_motion(self):
        """A one-frame :class:`~adherent_lite.mocap.motion.HumanMotion` of the N-pose (all frames
        world-aligned), e.g. for drawing the thesis Fig. 5.1 analogue."""
        J = len(self.names)
        return HumanMotion(t=[0.0], names=self.names, parents=self.parents, positions=self.rest_positions()[None],
                           orientations=np.tile(np.eye(3), (1, J, 1, 1)), offsets=self.offsets,
                           is_end_site=self.is_end_site, segment_map=SEGMENT_MAPS["xsens"],
                           source="synthetic skeleton, N-pose")
