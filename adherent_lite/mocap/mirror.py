"""Mirroring a whole human motion (thesis §5.2.1), used to double the dataset.

Taught in ``book/07_mocap_and_retargeting.ipynb``.

The thesis mirrors the base orientation about the world X–Z plane and swaps the left and right
limbs, mirroring their orientations about the body's mid-sagittal plane. Both are the same
operation on world poses: with M = diag(1, −1, 1) (the reflection y → −y),

    p'_j = M p_m(j),      R'_j = M R_m(j) M,

where m(j) is the left/right partner of segment j (itself for the pelvis, spine and head). MRM is
a proper rotation (det M² = 1), so every frame stays right-handed; in roll-pitch-yaw terms it flips
the signs of roll and yaw and keeps pitch, which is how the ADHERENT code writes it. Since M² = I
and m(m(j)) = j, mirroring twice gives the motion back exactly.

>>> import numpy as np
>>> from adherent_lite.mocap.motion import HumanMotion
>>> m = HumanMotion(t=[0.0], names=("Hips", "LeftHip", "RightHip"), parents=[-1, 0, 0],
...                 positions=[[[0, 0, 1], [0, 0.1, 0.9], [0, -0.1, 0.9]]],
...                 orientations=np.tile(np.eye(3), (1, 3, 1, 1)))
>>> mirror_motion(m).position("LeftHip")[0].tolist()
[0.0, 0.1, 0.9]
"""

from __future__ import annotations

import re
from dataclasses import replace

import numpy as np

MIRROR = np.diag([1.0, -1.0, 1.0])

_PATTERNS = (
    (re.compile(r"Left"), "Right"), (re.compile(r"Right"), "Left"),
    (re.compile(r"left"), "right"), (re.compile(r"right"), "left"),
    (re.compile(r"^(.*:)?L(?=[A-Z_])"), r"\1R"), (re.compile(r"^(.*:)?R(?=[A-Z_])"), r"\1L"),
    (re.compile(r"^(.*:)?l(?=[a-z])"), r"\1r"), (re.compile(r"^(.*:)?r(?=[a-z])"), r"\1l"),
    (re.compile(r"^(.*:)?l(?=[A-Z])"), r"\1r"), (re.compile(r"^(.*:)?r(?=[A-Z])"), r"\1l"),  # Daz lThigh
    (re.compile(r"_L_"), "_R_"), (re.compile(r"_R_"), "_L_"),  # iClone CC_Base_L_Thigh
)


def mirror_partners(names) -> np.ndarray:
    """Index of the left/right partner of each segment (itself when it has none).

    Recognises ``Left``/``Right`` anywhere in the name, the CMU prefixes ``L``/``R`` (``LHipJoint``,
    ``LThumb``) and ``l``/``r`` (``lhand``, Daz ``lThigh``), and iClone's ``_L_``/``_R_``
    (``CC_Base_L_Thigh``). A partner must exist in ``names``.
    """
    names = list(names)
    index = {n: i for i, n in enumerate(names)}
    partners = np.arange(len(names))
    for i, name in enumerate(names):
        for pattern, repl in _PATTERNS:
            if pattern.search(name):
                other = pattern.sub(repl, name, count=1)
                if other != name and other in index:
                    partners[i] = index[other]
                    break
    if np.any(partners[partners] != np.arange(len(names))):
        raise ValueError("inconsistent left/right pairing of segment names")
    return partners


def mirror_motion(motion):
    """The mirrored motion (thesis §5.2.1): swap left/right segments, reflect y → −y.

    Offsets are mirrored too, so the mirrored skeleton's forward kinematics reproduces the mirrored
    positions. Works for BVH motions and ADHERENT logs alike.
    """
    m = mirror_partners(motion.names)
    positions = motion.positions[:, m] @ MIRROR
    orientations = MIRROR @ motion.orientations[:, m] @ MIRROR
    offsets = motion.offsets[m] @ MIRROR
    return replace(motion, positions=positions, orientations=orientations, offsets=offsets,
                   source=f"mirror({motion.source})")
