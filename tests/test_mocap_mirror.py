"""Mirroring (thesis §5.2.1): an involution that reflects y and swaps left and right."""

from __future__ import annotations

import numpy as np
import pytest

from adherent_lite.mocap import CMU_CLIP, mirror_motion, read_bvh, shared_mocap_dir
from adherent_lite.mocap.mirror import MIRROR, mirror_partners
from adherent_lite.mocap.motion import chain_positions
from adherent_lite.mocap.synth import generate_clip


@pytest.fixture(scope="module")
def motion():
    return generate_clip("forward", duration=8.0, seed=5).motion


def test_mirroring_twice_is_the_identity(motion):
    back = mirror_motion(mirror_motion(motion))
    np.testing.assert_array_equal(back.positions, motion.positions)
    np.testing.assert_allclose(back.orientations, motion.orientations, atol=0)
    np.testing.assert_array_equal(back.offsets, motion.offsets)


def test_mirror_swaps_sides_reflects_y_and_keeps_frames_right_handed(motion):
    m = mirror_motion(motion)
    np.testing.assert_allclose(m.position("LeftFoot"), motion.position("RightFoot") * [1, -1, 1])
    np.testing.assert_allclose(m.position("Pelvis"), motion.position("Pelvis") * [1, -1, 1])
    np.testing.assert_allclose(np.linalg.det(m.orientations), 1.0, atol=1e-9)
    # roll and yaw change sign, pitch is kept (the ADHERENT formulation)
    from scipy.spatial.transform import Rotation

    a = Rotation.from_matrix(motion.orientation("Pelvis")).as_euler("xyz")
    b = Rotation.from_matrix(m.orientation("Pelvis")).as_euler("xyz")
    np.testing.assert_allclose(b, a * [-1, 1, -1], atol=1e-9)
    # the mirrored skeleton's forward kinematics reproduces the mirrored positions
    P = chain_positions(m.parents, m.offsets, m.positions[:, 0], m.orientations)
    np.testing.assert_allclose(P, m.positions, atol=1e-12)


def test_left_turns_become_right_turns(motion):
    m = mirror_motion(motion)
    heading = lambda mm: np.unwrap(np.arctan2(mm.orientation("Pelvis")[:, 1, 0], mm.orientation("Pelvis")[:, 0, 0]))
    np.testing.assert_allclose(heading(m), -heading(motion), atol=1e-9)
    assert np.allclose(MIRROR @ MIRROR, np.eye(3))


def test_partner_names():
    names = ["Hips", "LHipJoint", "RHipJoint", "LeftHip", "RightHip", "lhand", "rhand", "Chest", "LThumb", "RThumb"]
    p = mirror_partners(names)
    assert [names[i] for i in p] == ["Hips", "RHipJoint", "LHipJoint", "RightHip", "LeftHip", "rhand", "lhand",
                                     "Chest", "RThumb", "LThumb"]


@pytest.mark.skipif(shared_mocap_dir() is None or not (shared_mocap_dir() / CMU_CLIP).is_file(),
                    reason="real CMU clip not available")
def test_cmu_clip_mirrors_to_itself_twice():
    m = read_bvh(shared_mocap_dir() / CMU_CLIP)
    back = mirror_motion(mirror_motion(m))
    np.testing.assert_array_equal(back.positions, m.positions)
    assert (mirror_partners(m.names) != np.arange(m.n_segments)).sum() >= 20
