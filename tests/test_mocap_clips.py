"""Tests of the real-clip reader (adherent_lite.mocap.clips) and the Daz/iClone/MotionBuilder segment maps.

The oracle: one synthetic motion written in another skeleton convention (names, hierarchy, units,
frame rate, rest pose) must read back to the same WBGR segment motion and retarget to the same robot
trajectory as the original.
"""

from dataclasses import replace

import numpy as np
import pytest

from adherent_lite.mocap import SEGMENT_MAPS, detect_segment_map, read_bvh, write_bvh
from adherent_lite.mocap.clips import (drop_reference_frames, ground_motion, read_mocap_clip, rest_in_typical_pose,
                                       rest_is_standing, typical_pose)
from adherent_lite.mocap.mirror import mirror_partners
from adherent_lite.mocap.motion import HumanMotion
from adherent_lite.mocap.skeleton_maps import CONVENTION_MAPS
from adherent_lite.rigid import axis_rotation

# Xsens segment -> name in each convention (None: the segment is merged into its parent's child)
MOTIONBUILDER = {"Pelvis": "Hips", "L5": "LowerBack", "L3": "Spine", "T12": None, "T8": "Spine1", "Neck": "Neck",
                 "Head": "Head", "LeftShoulder": "LeftShoulder", "LeftUpperArm": "LeftArm",
                 "LeftForeArm": "LeftForeArm", "LeftHand": "LeftHand", "LeftUpperLeg": "LeftUpLeg",
                 "LeftLowerLeg": "LeftLeg", "LeftFoot": "LeftFoot", "LeftToe": "LeftToeBase"}
DAZ = {"Pelvis": "hip", "L5": "abdomen", "L3": None, "T12": None, "T8": "chest", "Neck": "neck", "Head": "head",
       "LeftShoulder": "lCollar", "LeftUpperArm": "lShldr", "LeftForeArm": "lForeArm", "LeftHand": "lHand",
       "LeftUpperLeg": "lThigh", "LeftLowerLeg": "lShin", "LeftFoot": "lFoot", "LeftToe": "lToe"}
ICLONE = {"Pelvis": "CC_Base_Hip", "L5": "CC_Base_Waist", "L3": "CC_Base_Spine01", "T12": None,
          "T8": "CC_Base_Spine02", "Neck": "CC_Base_NeckTwist01", "Head": "CC_Base_Head",
          "LeftShoulder": "CC_Base_L_Clavicle", "LeftUpperArm": "CC_Base_L_Upperarm",
          "LeftForeArm": "CC_Base_L_Forearm", "LeftHand": "CC_Base_L_Hand", "LeftUpperLeg": "CC_Base_L_Thigh",
          "LeftLowerLeg": "CC_Base_L_Calf", "LeftFoot": "CC_Base_L_Foot", "LeftToe": "CC_Base_L_ToeBase"}


def right_side(names: dict, left: str, right: str) -> dict:
    out = dict(names)
    for seg, name in names.items():
        if seg.startswith("Left"):
            out["Right" + seg[4:]] = None if name is None else name.replace(left, right, 1)
    return out


def convert(motion: HumanMotion, names: dict) -> HumanMotion:
    """``motion`` (Xsens names) renamed; segments named None are removed (children re-attached, offsets summed)."""
    keep = [j for j, n in enumerate(motion.names) if names.get(n.removesuffix("_End"), n) is not None]
    parents, offsets = [], []
    for j in keep:
        p, o = motion.parents[j], motion.offsets[j].copy()
        while p >= 0 and p not in keep:  # rest frames are world-aligned: offsets add up
            o += motion.offsets[p]
            p = motion.parents[p]
        parents.append(keep.index(p) if p >= 0 else -1)
        offsets.append(o)

    def rename(n):
        base = n.removesuffix("_End")
        return names.get(base, base) + ("_End" if n.endswith("_End") else "")

    return HumanMotion(t=motion.t, names=tuple(rename(motion.names[j]) for j in keep), parents=np.array(parents),
                       positions=motion.positions[:, keep], orientations=motion.orientations[:, keep],
                       offsets=np.array(offsets), is_end_site=motion.is_end_site[keep], source="converted")


@pytest.fixture(scope="module")
def robot():
    from adherent_lite.robots import icub

    return icub()


@pytest.fixture(scope="module")
def walk():
    from adherent_lite.mocap.synth import generate_clip

    return generate_clip("mixed", duration=5.0, seed=5, fps=120).motion


@pytest.fixture(scope="module")
def reference(walk, robot):
    from adherent_lite.retarget import retarget

    return retarget(walk.resample(60), robot, progress=False)


@pytest.mark.parametrize("convention, names, units, fps", [
    ("cmu_motionbuilder", right_side(MOTIONBUILDER, "Left", "Right"), 1.0, 120),
    ("daz", right_side(DAZ, "l", "r"), 0.01, 120),
    ("iclone", right_side(ICLONE, "_L_", "_R_"), 0.01, 60),
])
def test_same_motion_in_another_convention_retargets_the_same(tmp_path, walk, reference, robot, convention, names,
                                                              units, fps):
    from adherent_lite.retarget import retarget

    motion = convert(walk if fps == 120 else walk.resample(fps), names)
    assert detect_segment_map(motion.names) == SEGMENT_MAPS[convention]
    path = write_bvh(tmp_path / f"{convention}.bvh", motion, units=units)
    clip = read_mocap_clip(path)
    assert clip.segment_map == SEGMENT_MAPS[convention]
    assert clip.metadata["scale"] == units and clip.metadata["source_fps"] == fps
    assert clip.frame_rate == pytest.approx(60.0) and clip.n_frames == reference.n_frames
    assert clip.metadata["dropped_frames"] == 0 and abs(clip.metadata["ground_shift"]) < 0.01
    traj = retarget(clip, robot, progress=False)
    np.testing.assert_allclose(traj.joint_positions, reference.joint_positions, atol=1e-3)
    np.testing.assert_allclose(traj.base_poses, reference.base_poses, atol=1e-3)


def test_rest_pose_with_bones_up_is_re_rested(tmp_path, walk, reference, robot):
    """iClone-style: limbs point up in the rest pose, the channels carry the 180° that bring them down."""
    from adherent_lite.retarget import retarget

    motion = convert(walk.resample(60), right_side(ICLONE, "_L_", "_R_"))
    limbs = [j for j, n in enumerate(motion.names) if "_L_" in n or "_R_" in n]
    flip = np.tile(np.eye(3), (motion.n_segments, 1, 1))
    flip[limbs] = axis_rotation("x", np.pi)
    bones_up = rest_in_typical_pose(motion, rest=flip)
    assert not rest_is_standing(bones_up) and rest_is_standing(motion)
    np.testing.assert_allclose(bones_up.positions, motion.positions)  # the same motion, another rest pose
    clip = read_mocap_clip(write_bvh(tmp_path / "bones_up.bvh", bones_up, units=0.01))
    assert clip.metadata["rest"] == "typical pose" and rest_is_standing(clip)
    traj = retarget(clip, robot, progress=False)
    # the N-pose comes from the clip's mean posture: bone directions exact, twist about the bones close
    legs = [robot.joint_index(n) for n in robot.joint_names if n[2:].startswith(("hip", "knee", "ankle"))]
    err = np.degrees(np.abs(traj.joint_positions[:, legs] - reference.joint_positions[:, legs]))
    assert err.mean() < 2.0 and err.max() < 8.0
    wrong = retarget(read_bvh(tmp_path / "bones_up.bvh"), robot, progress=False)  # the rest pose as the N-pose
    assert np.degrees(np.abs(wrong.joint_positions[:, legs] - reference.joint_positions[:, legs])).mean() > 10


def test_typical_pose_is_identity_for_a_motion_that_stands_still(walk):
    still = walk.slice(0, 1)
    np.testing.assert_allclose(typical_pose(still)[walk.index("Pelvis")], np.eye(3), atol=1e-12)
    rel = np.swapaxes(still.orientation("Pelvis")[0], 0, 1) @ still.orientation("LeftFoot")[0]
    np.testing.assert_allclose(typical_pose(still)[walk.index("LeftFoot")], rel, atol=1e-9)


def test_units_detected_from_the_skeleton_size(tmp_path, walk):
    metres = read_mocap_clip(write_bvh(tmp_path / "m.bvh", walk, units=1.0))
    centimetres = read_mocap_clip(write_bvh(tmp_path / "cm.bvh", walk, units=0.01))
    assert (metres.metadata["scale"], centimetres.metadata["scale"]) == (1.0, 0.01)
    np.testing.assert_allclose(centimetres.positions, metres.positions, atol=1e-4)
    with pytest.raises(ValueError, match="cannot guess the length unit"):
        read_mocap_clip(write_bvh(tmp_path / "km.bvh", walk, units=1e3))


def test_resampling_to_60_hz(tmp_path, walk):
    clip = read_mocap_clip(write_bvh(tmp_path / "120.bvh", walk))
    np.testing.assert_allclose(clip.t, walk.t[::2], atol=1e-5)
    assert read_mocap_clip(write_bvh(tmp_path / "120b.bvh", walk), fps=120).n_frames == walk.n_frames
    t50 = np.arange(walk.n_frames) / 50.0
    with pytest.raises(ValueError, match="does not divide"):
        read_mocap_clip(write_bvh(tmp_path / "50.bvh", replace(walk, t=t50)))
    with pytest.raises(ValueError, match="fps must be"):
        read_mocap_clip(tmp_path / "120.bvh", fps=0)


def t_pose(motion: HumanMotion) -> np.ndarray:
    """World orientations of ``motion``'s first frame with both upper arms raised to horizontal."""
    R = motion.orientations[0].copy()
    for side, sign in (("Left", 1.0), ("Right", -1.0)):
        for seg in (f"{side}UpperArm", f"{side}ForeArm", f"{side}Hand", f"{side}Hand_End"):
            R[motion.index(seg)] = axis_rotation("x", sign * np.pi / 2)
    return R


def test_leading_t_pose_and_its_blend_are_dropped(walk):
    from adherent_lite.mocap.motion import chain_positions

    R0, R1 = t_pose(walk), walk.orientations[0]
    blend = [R0, R0] + [_slerp_arms(R0, R1, f) for f in (0.3, 0.6, 0.9)]
    R = np.concatenate([np.array(blend), walk.orientations])
    root = np.concatenate([np.repeat(walk.positions[:1, 0], 5, axis=0), walk.positions[:, 0]])
    positions = chain_positions(walk.parents, walk.offsets, root, R)
    t = np.arange(len(R)) / 120.0
    padded = replace(walk, t=t, positions=positions, orientations=R)
    out = drop_reference_frames(padded)
    assert out.metadata["dropped_frames"] == 5 and out.n_frames == walk.n_frames
    assert drop_reference_frames(walk).metadata["dropped_frames"] == 0
    with pytest.raises(ValueError, match="max_arm_speed"):
        drop_reference_frames(walk, max_arm_speed=-1.0)


def _slerp_arms(Ra, Rb, f):
    from adherent_lite.rigid import exp_so3, log_so3

    return np.array([a @ exp_so3(f * log_so3(a.T @ b)) for a, b in zip(Ra, Rb)])


def test_ground_motion_puts_the_feet_on_the_floor(walk):
    base = ground_motion(walk)
    lifted = ground_motion(replace(walk, positions=walk.positions + [0.0, 0.0, 1.0]))
    np.testing.assert_allclose(lifted.positions, base.positions, atol=1e-12)
    assert base.metadata["ground_shift"] - lifted.metadata["ground_shift"] == pytest.approx(1.0)
    assert abs(base.metadata["ground_shift"]) < 0.01  # the synthetic toes touch the floor already


def test_unknown_skeleton_keeps_its_clear_error(tmp_path, walk):
    odd = convert(walk, {n: f"bone{j}" for j, n in enumerate(walk.names) if not n.endswith("_End")})
    path = write_bvh(tmp_path / "odd.bvh", odd)
    with pytest.raises(ValueError, match="matches no known WBGR segment map"):
        read_mocap_clip(path)
    read_mocap_clip(path, segment_map={seg: f"bone{walk.index(seg)}" for seg in CONVENTION_MAPS["daz"]})


def test_mirror_partners_of_daz_and_iclone_names():
    names = ["hip", "lThigh", "rThigh", "lShldr", "rShldr", "leftEye", "rightEye", "abdomen",
             "CC_Base_L_Thigh", "CC_Base_R_Thigh", "CC_Base_Hip", "CC_Base_L_ToeBase_End", "CC_Base_R_ToeBase_End"]
    p = mirror_partners(names)
    assert [names[k] for k in p] == ["hip", "rThigh", "lThigh", "rShldr", "lShldr", "rightEye", "leftEye", "abdomen",
                                     "CC_Base_R_Thigh", "CC_Base_L_Thigh", "CC_Base_Hip", "CC_Base_R_ToeBase_End",
                                     "CC_Base_L_ToeBase_End"]


SHIPPED = {  # file stem -> (segment map, metres per file unit, source fps)
    "cmu_07_01_walk_daz": ("daz", 0.01, 120), "cmu_07_02_walk_daz": ("daz", 0.01, 120),
    "cmu_07_04_slow_walk_daz": ("daz", 0.01, 120), "cmu_08_01_walk_daz": ("daz", 0.01, 120),
    "cmu_02_01_walk_daz": ("daz", 0.01, 120), "cmu_131_01_start_walk_stop": ("cmu", 1.0, 120),
    "cmu_06_06_backward_dribble_iclone": ("iclone", 0.01, 60), "cmu_06_08_sideways_dribble_iclone": ("iclone", 0.01, 60),
    "cmu_06_10_dribble_90deg_left_turns_iclone": ("iclone", 0.01, 60),
}


@pytest.mark.parametrize("stem", sorted(SHIPPED))
def test_shipped_cmu_clips_read_as_clean_60_hz_walking(stem, robot):
    from adherent_lite import data_path
    from adherent_lite.retarget import orientation_error_summary, retarget

    key, scale, fps = SHIPPED[stem]
    clip = read_mocap_clip(data_path("mocap", "cmu", f"{stem}.bvh.gz"))
    assert clip.segment_map == SEGMENT_MAPS[key]
    assert (clip.metadata["scale"], clip.metadata["source_fps"], round(clip.frame_rate)) == (scale, fps, 60)
    assert clip.metadata["dropped_frames"] == (5 if key == "daz" else 0)  # the Daz files blend in from a T-pose
    assert (clip.metadata.get("rest") == "typical pose") == (key == "iclone")
    feet = clip.positions[:, [clip.index("LeftFoot"), clip.index("RightFoot")], 2]
    assert 0.0 < np.median(feet) < 0.2  # ankles just above the floor
    errors = orientation_error_summary(retarget(clip.slice(0, 120), robot, progress=False))
    legs = [v[0] for k, v in errors.items() if k[2:] in ("upper_leg", "lower_leg", "foot")]
    assert max(legs) < 20.0  # degrees, mean over the frames


def test_gzipped_copy_reads_like_the_shared_original():
    from adherent_lite import data_path
    from adherent_lite.mocap import shared_mocap_dir

    original = shared_mocap_dir() and shared_mocap_dir() / "cmu" / "cmu_07_01_walk_daz.bvh"
    if not original or not original.is_file():
        pytest.skip("the shared CMU clips are not here")
    a, b = read_bvh(original), read_bvh(data_path("mocap", "cmu", "cmu_07_01_walk_daz.bvh.gz"))
    np.testing.assert_array_equal(a.positions, b.positions)


def test_retarget_cli_reader_takes_gzipped_bvh():
    from adherent_lite import data_path
    from adherent_lite.retarget import read_motion

    m = read_motion(data_path("mocap", "cmu", "cmu_131_01_start_walk_stop.bvh.gz"))
    assert m.segment_map == SEGMENT_MAPS["cmu"] and m.metadata["format"] == "bvh"
