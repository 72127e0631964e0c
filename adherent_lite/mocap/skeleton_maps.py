"""WBGR segment maps of the BVH skeleton conventions found in CMU-derived downloads (thesis §5.1.1).

Taught in ``book/07_mocap_and_retargeting.ipynb``.

Each map says which joint of a skeleton plays each of the 13 WBGR segments
(:data:`adherent_lite.mocap.segments.WBGR_SEGMENTS`). A BVH joint's frame moves the bone hanging
from it, so the thigh is the joint at the hip, the shank the one at the knee, and so on. T8 is the
joint that carries the shoulders and the neck (upper thorax).

- ``daz``: the Daz/Poser skeleton of many CMU conversions (``hip``, ``abdomen``, ``chest``, ``neck``,
  ``head``, ``lButtock``/``lThigh``/``lShin``/``lFoot``, ``lCollar``/``lShldr``/``lForeArm``...),
  centimetres. ``hip`` is the pelvis (its child ``lButtock`` carries the thigh's rest offset).
- ``iclone``: Reallusion iClone / Character Creator (``CC_Base_Hip``, ``CC_Base_Waist``,
  ``CC_Base_Spine01``/``02``, ``CC_Base_L_Thigh``/``_Calf``/``_Foot``, ``CC_Base_L_Upperarm``/
  ``_Forearm``...), centimetres, with twist and "share" bones beside the main chain. The pelvis is
  the root ``CC_Base_Hip``, which stays upright while walking; its child ``CC_Base_Pelvis`` (the legs'
  parent) is tilted by a constant ~12° in the CMU conversions.

The CMU 3ds Max-friendly (``Hips``/``LeftHip``/``LeftKnee``...) and MotionBuilder-friendly
(``Hips``/``LeftUpLeg``/``LeftLeg``/``Spine1``...) maps live with the Xsens one in
:data:`adherent_lite.mocap.segments.SEGMENT_MAPS`, which includes these.

>>> CONVENTION_MAPS["daz"]["LeftLowerLeg"], CONVENTION_MAPS["iclone"]["T8"]
('lShin', 'CC_Base_Spine02')
"""

from __future__ import annotations

CONVENTION_MAPS: dict[str, dict[str, str]] = {
    "daz": {
        "Pelvis": "hip", "T8": "chest", "Head": "head",
        "LeftUpperLeg": "lThigh", "LeftLowerLeg": "lShin", "LeftFoot": "lFoot",
        "RightUpperLeg": "rThigh", "RightLowerLeg": "rShin", "RightFoot": "rFoot",
        "LeftUpperArm": "lShldr", "LeftForeArm": "lForeArm",
        "RightUpperArm": "rShldr", "RightForeArm": "rForeArm",
    },
    "iclone": {
        "Pelvis": "CC_Base_Hip", "T8": "CC_Base_Spine02", "Head": "CC_Base_Head",
        "LeftUpperLeg": "CC_Base_L_Thigh", "LeftLowerLeg": "CC_Base_L_Calf", "LeftFoot": "CC_Base_L_Foot",
        "RightUpperLeg": "CC_Base_R_Thigh", "RightLowerLeg": "CC_Base_R_Calf", "RightFoot": "CC_Base_R_Foot",
        "LeftUpperArm": "CC_Base_L_Upperarm", "LeftForeArm": "CC_Base_L_Forearm",
        "RightUpperArm": "CC_Base_R_Upperarm", "RightForeArm": "CC_Base_R_Forearm",
    },
}
"""Segment maps of the Daz/Poser and iClone skeletons (WBGR segment -> joint name)."""
