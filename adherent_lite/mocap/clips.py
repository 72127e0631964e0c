"""Reading real mocap clips (CMU conversions) into clean 60 Hz walking for retargeting (thesis §5.2).

Taught in ``book/07_mocap_and_retargeting.ipynb``.

Downloads of the CMU database come in several skeleton conventions (see
:mod:`adherent_lite.mocap.skeleton_maps`), in centimetres or metres, at 120 or 60 fps, and with
artefacts of the conversion. :func:`read_mocap_clip` reads any of them the same way:

1. :func:`~adherent_lite.mocap.read_bvh` with the units guessed from the rest-pose height and the
   skeleton's WBGR segment map detected from its joint names;
2. :func:`drop_reference_frames`: some conversions start from the T-pose they were retargeted
   from (the Daz/Poser CMU files blend from it into the motion over their first 4 frames at 120 fps);
3. :func:`ground_motion`: the floor at z = 0 (the iClone files put the root's rest height in its
   OFFSET and only a displacement in its position channels, so read as written the feet are 1 m
   below the floor);
4. :func:`rest_in_typical_pose` when the skeleton's rest pose is not a standing one: WBGR calibrates
   from the rest pose (:func:`~adherent_lite.mocap.reference_orientations`), but the iClone rest pose
   has every bone pointing up, the channels carrying ~180° rotations that bring the legs down, so
   the N-pose (and the knee's facing) cannot be read from it;
5. :meth:`~adherent_lite.mocap.HumanMotion.resample` to 60 Hz (the rate of the thesis dataset).

>>> import tempfile, os
>>> from adherent_lite.mocap import write_bvh
>>> from adherent_lite.mocap.synth import generate_clip
>>> path = os.path.join(tempfile.mkdtemp(), "walk_cm_120.bvh")
>>> m = generate_clip("forward", duration=4.0, seed=0, fps=120).motion
>>> _ = write_bvh(path, m, units=0.01)
>>> clip = read_mocap_clip(path)
>>> round(clip.frame_rate), clip.metadata["scale"], clip.metadata["dropped_frames"]
(60, 0.01, 0)
"""

from __future__ import annotations

import os
from dataclasses import replace

import numpy as np

from adherent_lite.checks import as_positive
from adherent_lite.mocap.skeleton import require_segment_map

T_POSE_TOLERANCE = np.radians(30.0)
"""An upper arm within this angle of horizontal is in a T-pose."""
MAX_ARM_SPEED = np.radians(300.0)
"""Upper-arm angular speed [rad/s] above which leading frames count as a blend from the T-pose
(walking arm swing stays well below: about 100°/s)."""


def _arm_directions(motion) -> np.ndarray:
    """(N, 2, 3) unit directions of the left and right upper arms (shoulder to elbow)."""
    out = []
    for side in ("Left", "Right"):
        bone = motion.position(f"{side}ForeArm") - motion.position(f"{side}UpperArm")
        out.append(bone / np.linalg.norm(bone, axis=-1, keepdims=True))
    return np.stack(out, axis=1)


def drop_reference_frames(motion, max_arm_speed: float = MAX_ARM_SPEED):
    """The motion without its leading reference-pose frames (and the blend out of them).

    Drops frames from the start while the upper arms are in a T-pose (within 30° of horizontal) or
    turn faster than ``max_arm_speed`` toward the next frame. The count is kept in
    ``metadata["dropped_frames"]``. A motion that starts in motion is returned unchanged (count 0).
    """
    require_segment_map(motion)
    max_arm_speed = as_positive(max_arm_speed, "max_arm_speed")
    arms = _arm_directions(motion)
    t_pose = np.any(np.abs(arms[..., 2]) < np.sin(T_POSE_TOLERANCE), axis=1)
    turn = np.arccos(np.clip(np.sum(arms[1:] * arms[:-1], axis=-1), -1.0, 1.0)).max(axis=1)
    fast = np.append(turn / np.diff(motion.t) > max_arm_speed, False)
    settled = np.flatnonzero(~(t_pose | fast))
    if settled.size == 0:
        raise ValueError(f"{motion.source}: every frame looks like a reference pose (T-pose or arm blend)")
    k = int(settled[0])
    out = motion.slice(k) if k else motion
    return replace(out, metadata={**motion.metadata, "dropped_frames": k})


def _foot_subtree(motion) -> list[int]:
    feet = [motion.index(seg) for seg in ("LeftFoot", "RightFoot")]
    members = list(feet)
    for j, parent in enumerate(motion.parents):
        if parent in members:
            members.append(j)
    return members


def ground_motion(motion, percentile: float = 1.0):
    """The motion shifted vertically so its feet touch z = 0.

    The floor is the ``percentile`` (default 1 %, robust to a stray frame) of the per-frame lowest
    point of the feet (foot segments and their descendants: toes, end sites). The shift is kept in
    ``metadata["ground_shift"]`` [m].
    """
    require_segment_map(motion)
    z = motion.positions[:, _foot_subtree(motion), 2]
    lowest = np.nanmin(z, axis=1)
    if not np.any(np.isfinite(lowest)):
        raise ValueError(f"{motion.source}: the motion has no foot positions to find the floor from")
    shift = -float(np.nanpercentile(lowest, percentile))
    positions = motion.positions + np.array([0.0, 0.0, shift])
    return replace(motion, positions=positions, metadata={**motion.metadata, "ground_shift": shift})


def _chordal_mean(R: np.ndarray) -> np.ndarray:
    """The rotation closest (Frobenius) to the mean of the rotations (N, ..., 3, 3) over axis 0."""
    U, _, Vt = np.linalg.svd(R.mean(axis=0))
    D = np.ones(U.shape[:-1])
    D[..., -1] = np.sign(np.linalg.det(U @ Vt))
    return (U * D[..., None, :]) @ Vt


def typical_pose(motion) -> np.ndarray:
    """(J, 3, 3) each segment's mean orientation relative to the pelvis over the clip (chordal mean).

    With the pelvis upright and facing +x this is the clip's average posture: bones near their
    standing directions, knees and feet facing forward.
    """
    pelvis = motion.orientation("Pelvis")
    return _chordal_mean(np.swapaxes(pelvis, -1, -2)[:, None] @ motion.orientations)


def rest_in_typical_pose(motion, rest=None):
    """The same motion on a skeleton whose rest pose is ``rest`` (default :func:`typical_pose`).

    Each segment frame is changed by a constant rotation, ᴵR'_j = ᴵR_j R̄_jᵀ, and the offsets follow,
    o'_j = R̄_p o_j (p the parent): positions (forward kinematics p_j = p_p + ᴵR'_p o'_j) are
    unchanged, and with all R' = I the skeleton stands in the pose R̄. The rest pose is where
    :func:`~adherent_lite.mocap.reference_orientations` reads the N-pose, so this gives skeletons
    whose own rest pose is not standing a meaningful WBGR calibration.
    """
    rest = typical_pose(motion) if rest is None else np.asarray(rest, dtype=float)
    if rest.shape != (motion.n_segments, 3, 3):
        raise ValueError(f"rest must have shape ({motion.n_segments}, 3, 3); got {rest.shape}")
    parents = motion.parents
    offsets = np.where(parents[:, None] >= 0,
                       np.einsum("jab,jb->ja", rest[np.maximum(parents, 0)], motion.offsets), motion.offsets)
    return replace(motion, orientations=motion.orientations @ np.swapaxes(rest, -1, -2)[None], offsets=offsets,
                   metadata={**motion.metadata, "rest": "typical pose"})


def rest_is_standing(motion, tolerance: float = np.radians(45.0)) -> bool:
    """True when both thighs point down (within ``tolerance``) in the rest pose."""
    from adherent_lite.mocap.skeleton import rest_positions

    rest = rest_positions(motion)
    for side in ("Left", "Right"):
        bone = rest[motion.index(f"{side}LowerLeg")] - rest[motion.index(f"{side}UpperLeg")]
        if -bone[2] < np.cos(tolerance) * np.linalg.norm(bone):
            return False
    return True


def read_mocap_clip(path: str | os.PathLike, fps: float = 60.0, scale: float | str = "auto",
                    segment_map: dict[str, str] | None = None):
    """A real BVH clip as clean walking at ``fps`` (module docstring: read, trim, ground, resample).

    ``scale`` and ``segment_map`` are passed to :func:`~adherent_lite.mocap.read_bvh`; the motion's
    ``metadata`` records the units (``scale``, metres per file unit), the source frame rate
    (``source_fps``; a frame time printed with a few decimals, 0.0166667 s, is snapped to the whole
    rate it stands for, 60 fps), ``dropped_frames`` (at the source rate), ``ground_shift`` and, for a re-rested
    skeleton, ``rest``. Raises
    ValueError for a skeleton that matches no segment map, and for a source rate that ``fps``
    does not divide.
    """
    from adherent_lite.mocap.bvh import read_bvh

    fps = as_positive(fps, "fps")
    motion = read_bvh(path, scale=scale, segment_map=segment_map)
    require_segment_map(motion)
    source_fps = motion.frame_rate
    if abs(source_fps - round(source_fps)) < 1e-3 * source_fps:  # "Frame Time: 0.0166667" means 60 fps
        source_fps = round(source_fps)
        motion = replace(motion, t=motion.t[0] + np.arange(motion.n_frames) / source_fps)
    motion = ground_motion(drop_reference_frames(motion))
    if not rest_is_standing(motion):
        motion = rest_in_typical_pose(motion)
    motion = motion.resample(fps)
    return replace(motion, metadata={**motion.metadata, "source_fps": source_fps})
