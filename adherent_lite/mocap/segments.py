"""The 13 WBGR human segments and the maps that name them in each skeleton (thesis §5.1.1, Fig. 5.1).

Taught in ``book/07_mocap_and_retargeting.ipynb``. WBGR pairs human and robot link frames
(thesis Fig. 5.1); this book uses 13 human segments: the pelvis drives the robot base (full pose),
the other 12 give orientation targets (the correspondences of the original ADHERENT code). Each supported skeleton names those segments
differently; :data:`SEGMENT_MAPS` lists, per skeleton, which of its joints plays each WBGR segment
(a BVH joint's frame moves the bone that hangs from it, so e.g. CMU's ``LeftHip`` joint carries the
thigh), and :func:`detect_segment_map` picks the first map whose names are all present.

This module is the leaf of :mod:`adherent_lite.mocap`: names only, no motion data, so both
:mod:`~adherent_lite.mocap.motion` and :mod:`~adherent_lite.mocap.skeleton` can import it.

>>> detect_segment_map(["Hips", "Chest2", "Head", "LeftHip", "LeftKnee", "LeftAnkle", "RightHip",
...     "RightKnee", "RightAnkle", "LeftShoulder", "LeftElbow", "RightShoulder", "RightElbow"])["T8"]
'Chest2'
"""

from __future__ import annotations

from typing import Iterable

from adherent_lite.mocap.skeleton_maps import CONVENTION_MAPS

WBGR_SEGMENTS = (
    "Pelvis", "T8", "Head",
    "LeftUpperLeg", "LeftLowerLeg", "LeftFoot",
    "RightUpperLeg", "RightLowerLeg", "RightFoot",
    "LeftUpperArm", "LeftForeArm", "RightUpperArm", "RightForeArm",
)
"""The 13 human segments of WBGR, numbered 1..13 in this order in the book's Fig. 5.1 analogue."""

SEGMENT_MAPS: dict[str, dict[str, str]] = {
    # Xsens MVN names: the ADHERENT dataset and this book's synthetic skeleton.
    "xsens": {s: s for s in WBGR_SEGMENTS},
    # CMU database, ASF-derived BVH (e.g. 131_01: Hips, LeftHip, LeftKnee, ..., Chest2, LeftShoulder).
    "cmu": {
        "Pelvis": "Hips", "T8": "Chest2", "Head": "Head",
        "LeftUpperLeg": "LeftHip", "LeftLowerLeg": "LeftKnee", "LeftFoot": "LeftAnkle",
        "RightUpperLeg": "RightHip", "RightLowerLeg": "RightKnee", "RightFoot": "RightAnkle",
        "LeftUpperArm": "LeftShoulder", "LeftForeArm": "LeftElbow",
        "RightUpperArm": "RightShoulder", "RightForeArm": "RightElbow",
    },
    # CMU "cgspeed"/MotionBuilder-style BVH (Hips, LeftUpLeg, LeftLeg, Spine1, LeftArm, LeftForeArm).
    "cmu_motionbuilder": {
        "Pelvis": "Hips", "T8": "Spine1", "Head": "Head",
        "LeftUpperLeg": "LeftUpLeg", "LeftLowerLeg": "LeftLeg", "LeftFoot": "LeftFoot",
        "RightUpperLeg": "RightUpLeg", "RightLowerLeg": "RightLeg", "RightFoot": "RightFoot",
        "LeftUpperArm": "LeftArm", "LeftForeArm": "LeftForeArm",
        "RightUpperArm": "RightArm", "RightForeArm": "RightForeArm",
    },
    # Daz/Poser (hip, lThigh...) and iClone (CC_Base_*) conversions: see skeleton_maps.
    **CONVENTION_MAPS,
}


def detect_segment_map(names: Iterable[str]) -> dict[str, str] | None:
    """The first map of :data:`SEGMENT_MAPS` whose 13 names all appear in ``names`` (else None).

    A ``mixamorig:``-style prefix is tolerated. For MotionBuilder-style skeletons with a ``Spine2``
    (mixamo), T8 is ``Spine2`` (the upper thorax) instead of ``Spine1``.
    """
    names = list(names)
    if not all(isinstance(n, str) for n in names):
        raise TypeError("names must be strings")
    present = set(names)
    for prefix in [""] + sorted({n.split(":")[0] + ":" for n in names if ":" in n}):
        for key, mapping in SEGMENT_MAPS.items():
            full = {seg: prefix + name for seg, name in mapping.items()}
            if key == "cmu_motionbuilder" and prefix + "Spine2" in present:
                full["T8"] = prefix + "Spine2"
            if all(v in present for v in full.values()):
                return full
    return None


def require_segment_map(motion) -> dict[str, str]:
    """``motion.segment_map``, or a ValueError listing what the known maps miss."""
    if motion.segment_map is not None:
        return motion.segment_map
    hints = []
    for key, mapping in SEGMENT_MAPS.items():
        missing = [v for v in mapping.values() if v not in motion.names]
        hints.append(f"{key}: missing {missing[:5]}{'...' if len(missing) > 5 else ''}")
    raise ValueError("the motion's skeleton matches no known WBGR segment map (" + "; ".join(hints) +
                     "); pass segment_map={WBGR segment: skeleton name} for the 13 segments "
                     f"{list(WBGR_SEGMENTS)}")
