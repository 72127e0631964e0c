"""BVH reading and writing (adherent_lite.mocap.bvh): hand-computed kinematics, pinocchio as an
independent forward-kinematics oracle, scipy's Euler angles, round trips and malformed files."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from scipy.spatial.transform import Rotation

from adherent_lite.mocap import (CMU_CLIP, BVHError, detect_segment_map, read_bvh, reference_orientations,
                                 shared_mocap_dir, write_bvh)
from adherent_lite.mocap.bvh import AXIS_MAPS, parse_bvh
from adherent_lite.mocap.synth import generate_clip

TINY = """HIERARCHY
ROOT Hips
{
  OFFSET 0 0 0
  CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation
  JOINT Spine
  {
    OFFSET 0 10 0
    CHANNELS 3 Zrotation Xrotation Yrotation
    JOINT Arm
    {
      OFFSET 20 0 0
      CHANNELS 3 Zrotation Xrotation Yrotation
      End Site
      {
        OFFSET 30 0 0
      }
    }
  }
}
MOTION
Frames: 2
Frame Time: 0.5
1 100 2 0 0 0 0 0 0 0 0 0
0 100 0 90 0 0 0 0 0 0 0 90
"""
CMU = shared_mocap_dir() / CMU_CLIP if shared_mocap_dir() else None
needs_cmu = pytest.mark.skipif(CMU is None or not CMU.is_file(), reason="real CMU clip not available")


def write(tmp_path, text, name="clip.bvh"):
    path = tmp_path / name
    path.write_text(text)
    return path


def test_tiny_file_hand_computed_kinematics(tmp_path):
    """Frame 1: Hips rotated 90° about the file's z, Arm 90° about its y. Known by hand (file Y-up):
    Spine at root + Rz(90)(0,10,0) = (-10, 100, 0); Arm at Spine + Rz(90)(20,0,0) = (-10, 120, 0);
    end at Arm + Rz(90)Ry(90)(30,0,0) = Arm + Rz(90)(0,0,-30) = (-10, 120, -30)."""
    m = read_bvh(write(tmp_path, TINY), scale=0.01)
    assert m.names == ("Hips", "Spine", "Arm", "Arm_End")
    assert m.is_end_site.tolist() == [False, False, False, True]
    np.testing.assert_allclose(m.t, [0.0, 0.5])
    P = AXIS_MAPS["y"]
    expected_file = np.array([[0, 100, 0], [-10, 100, 0], [-10, 120, 0], [-10, 120, -30]]) * 0.01
    np.testing.assert_allclose(m.positions[1], expected_file @ P.T, atol=1e-12)
    frame0 = np.array([[1, 100, 2], [1, 110, 2], [21, 110, 2], [51, 110, 2]]) * 0.01
    np.testing.assert_allclose(m.positions[0], frame0 @ P.T, atol=1e-12)
    # world Z-up: the file's (x, y, z) = (-10, 120, -30) cm is world (z, x, y) = (-0.30, -0.10, 1.20) m
    np.testing.assert_allclose(m.position("Arm_End")[1], [-0.30, -0.10, 1.20], atol=1e-12)
    R_file = Rotation.from_euler("ZXY", [90, 0, 0], degrees=True).as_matrix() @ \
        Rotation.from_euler("ZXY", [0, 0, 90], degrees=True).as_matrix()  # Arm: Yrotation 90
    np.testing.assert_allclose(m.orientation("Arm")[1], P @ R_file @ P.T, atol=1e-12)


def test_units_are_guessed_from_the_rest_height(tmp_path):
    text = TINY.replace("OFFSET 0 10 0", "OFFSET 0 100 0").replace("OFFSET 30 0 0", "OFFSET 0 70 0")
    m = read_bvh(write(tmp_path, text))  # rest height 170 file units -> centimetres
    assert m.metadata["scale"] == 0.01
    with pytest.raises(ValueError, match="cannot guess the length unit"):
        read_bvh(write(tmp_path, TINY, "small.bvh"))  # rest height 10 units fits no unit
    with pytest.raises(ValueError, match="scale must be positive"):
        read_bvh(write(tmp_path, TINY, "neg.bvh"), scale=-1.0)
    with pytest.raises(ValueError, match="up must be"):
        read_bvh(write(tmp_path, TINY, "up.bvh"), scale=0.01, up="x")


def test_z_up_files_are_not_rotated(tmp_path):
    m = read_bvh(write(tmp_path, TINY), scale=0.01, up="z")
    np.testing.assert_allclose(m.position("Spine")[0], [0.01, 1.10, 0.02], atol=1e-12)


@pytest.mark.parametrize("order", ["XYZ", "XZY", "YXZ", "YZX", "ZXY", "ZYX"])
def test_every_rotation_order_matches_scipy_intrinsic_euler(tmp_path, order):
    angles = [25.0, -40.0, 70.0]
    chans = " ".join(f"{a}rotation" for a in order)
    text = (f"HIERARCHY\nROOT A\n{{\n OFFSET 0 0 0\n CHANNELS 3 {chans}\n End Site\n {{\n  OFFSET 0 1 0\n }}\n}}\n"
            f"MOTION\nFrames: 1\nFrame Time: 0.01\n{' '.join(map(str, angles))}\n")
    m = read_bvh(write(tmp_path, text), scale=1.0)
    R_file = Rotation.from_euler(order, angles, degrees=True).as_matrix()  # upper case = intrinsic
    P = AXIS_MAPS["y"]
    np.testing.assert_allclose(m.orientations[0, 0], P @ R_file @ P.T, atol=1e-12)


def pinocchio_model_of(skeleton) -> tuple[pin.Model, list[int]]:
    """The BVH skeleton as a pinocchio model: 3 prismatic + revolute joints per channel, in file axes."""
    model = pin.Model()
    frame_of = []
    joint_ids = {}
    for j, (name, parent, chans) in enumerate(zip(skeleton.names, skeleton.parents, skeleton.channels)):
        parent_id = 0 if parent < 0 else joint_ids[parent]
        placement = pin.SE3(np.eye(3), skeleton.offsets[j] if parent >= 0 or not chans else np.zeros(3))
        jid = parent_id
        for k, c in enumerate(chans):
            axis = "XYZ".index(c[0])
            jm = (pin.JointModelPX, pin.JointModelPY, pin.JointModelPZ)[axis]() if "position" in c else \
                (pin.JointModelRX, pin.JointModelRY, pin.JointModelRZ)[axis]()
            jid = model.addJoint(jid, jm, placement if k == 0 else pin.SE3.Identity(), f"{name}_{c}")
        if not chans:
            jid = model.addJoint(jid, pin.JointModelRX(), placement, f"{name}_fixed")
        joint_ids[j] = jid
        frame_of.append(jid)
    return model, frame_of


def pinocchio_positions(path, frames) -> tuple[np.ndarray, np.ndarray, object]:
    skeleton, _, values = parse_bvh(path.read_text(), path)
    model, ids = pinocchio_model_of(skeleton)
    data = model.createData()
    out = []
    for f in frames:
        q = []
        for j, chans in enumerate(skeleton.channels):
            cols = values[f, skeleton.columns[j]:skeleton.columns[j] + len(chans)]
            q += [v if "position" in c else np.radians(v) for c, v in zip(chans, cols)]
            if not chans:
                q.append(0.0)
        pin.forwardKinematics(model, data, np.array(q))
        out.append([data.oMi[i].translation.copy() for i in ids])
    return np.array(out), skeleton


def test_forward_kinematics_matches_pinocchio_on_a_synthetic_clip(tmp_path):
    clip = generate_clip("mixed", duration=6.0, seed=4)
    path = write_bvh(tmp_path / "synth.bvh", clip.motion, rotation_order="YXZ")
    m = read_bvh(path)
    frames = [0, 97, 250, 359]
    expected, _ = pinocchio_positions(path, frames)
    np.testing.assert_allclose(m.positions[frames], expected @ AXIS_MAPS["y"].T, atol=1e-12)


@needs_cmu
def test_forward_kinematics_matches_pinocchio_on_the_cmu_clip():
    m = read_bvh(CMU)
    frames = [0, 300, 700, 994]
    expected, skeleton = pinocchio_positions(CMU, frames)
    np.testing.assert_allclose(m.positions[frames], expected @ AXIS_MAPS["y"].T * m.metadata["scale"], atol=1e-12)
    assert m.n_frames == 995 and abs(m.frame_rate - 120.0) < 0.01
    assert m.segment_map == detect_segment_map(m.names) and m.segment_map["LeftUpperLeg"] == "LeftHip"


@needs_cmu
def test_cmu_reference_pose_straightens_the_splayed_rest_bones():
    """CMU's rest pose spreads the thighs by ~20°; the N-pose reference turns every WBGR bone to vertical."""
    m = read_bvh(CMU)
    ref = reference_orientations(m)
    from adherent_lite.mocap.skeleton import rest_positions

    rest = rest_positions(m)
    for seg, child, sign in (("LeftUpperLeg", "LeftLowerLeg", -1), ("RightLowerLeg", "RightFoot", -1),
                             ("T8", "Head", 1), ("LeftUpperArm", "LeftForeArm", -1)):
        a, b = m.index(seg), m.index(child)
        bone = rest[b] - rest[a]
        np.testing.assert_allclose(ref[seg] @ bone / np.linalg.norm(bone), [0, 0, sign], atol=1e-9)
    angle = np.degrees(np.linalg.norm(Rotation.from_matrix(ref["LeftUpperLeg"]).as_rotvec()))
    assert 15 < angle < 25


def test_write_read_round_trip(tmp_path):
    clip = generate_clip("side", duration=5.0, seed=2)
    for units, order in ((1.0, "ZXY"), (0.01, "XYZ")):
        path = write_bvh(tmp_path / f"rt{units}.bvh", clip.motion, rotation_order=order, units=units)
        back = read_bvh(path, scale=units)
        assert back.names == clip.motion.names
        np.testing.assert_allclose(back.positions, clip.motion.positions, atol=2e-5)
        np.testing.assert_allclose(back.orientations, clip.motion.orientations, atol=2e-6)
        np.testing.assert_allclose(back.t, clip.motion.t, atol=1e-6)


def malformed(tmp_path, old, new):
    return write(tmp_path, TINY.replace(old, new), "bad.bvh")


@pytest.mark.parametrize("old, new, line, message", [
    ("0 100 0 90 0 0 0 0 0 0 0 90\n", "", 24, "truncated MOTION block"),
    ("0 100 0 90 0 0 0 0 0 0 0 90", "0 100 0 90 0 0 0 0 0 0 0", 25, "has 11 values; the hierarchy declares 12"),
    ("1 100 2 0", "1 abc 2 0", 24, "non-numeric value 'abc'"),
    ("1 100 2 0", "1 nan 2 0", 24, "non-finite"),
    ("Zrotation Xrotation Yrotation\n    JOINT Arm", "Zrotation Xrotation Wrotation\n    JOINT Arm", 9, "unknown channel 'Wrotation'"),
    ("OFFSET 20 0 0", "OFFSET 20 x 0", 12, "OFFSET y must be a number"),
    ("Frames: 2", "Frames: two", 22, "Frames must be a non-negative integer"),
    ("Frame Time: 0.5", "Frame Time: -0.5", 23, "Frame Time must be positive"),
    ("  JOINT Spine", "  BONE Spine", 6, "expected JOINT, End Site"),
    ("0 100 0 90 0 0 0 0 0 0 0 90\n", "0 100 0 90 0 0 0 0 0 0 0 90\n1 1 1 1 1 1 1 1 1 1 1 1\n", 26, "more frame lines"),
])
def test_malformed_files_name_the_line(tmp_path, old, new, line, message):
    path = malformed(tmp_path, old, new)
    with pytest.raises(BVHError, match=message) as info:
        read_bvh(path, scale=0.01)
    assert info.value.line == line
    assert str(info.value).startswith(f"{path}:{line}:")


def test_missing_file_and_truncated_hierarchy(tmp_path):
    with pytest.raises(FileNotFoundError):
        read_bvh(tmp_path / "nope.bvh")
    path = write(tmp_path, TINY.split("MOTION")[0][:-40], "cut.bvh")
    with pytest.raises(BVHError, match="unexpected end of file"):
        read_bvh(path, scale=0.01)
