"""Tests of adherent_lite.mann.crouch: the crouch button's desired head trajectory and its blending
(thesis §6.3.2, Eq. 5.4.3 with τ_H = 1.5), against values computed by hand."""

import numpy as np
import pytest

from adherent_lite.mann import crouch as C

# t^1.5 for t = 0, 1/5, ..., 1, by hand: 0.2^1.5 = 0.2 · √0.2 = 0.0894427, 0.4 · √0.4 = 0.2529822,
# 0.6 · √0.6 = 0.4647580, 0.8 · √0.8 = 0.7155418
W = np.array([0.0, 0.0894427, 0.2529822, 0.4647580, 0.7155418, 1.0])


def test_desired_trajectory_is_constant_at_the_upright_or_crouched_values():
    targets = C.HeadTargets(upright=(-0.05, 0.85), crouched=(-0.17, 0.70))
    np.testing.assert_array_equal(C.desired_head_trajectory(False, targets), [[-0.05, 0.85]] * 6)
    np.testing.assert_array_equal(C.desired_head_trajectory(True, targets), [[-0.17, 0.70]] * 6)
    assert C.desired_head_trajectory(True, targets, n_points=3).shape == (3, 2)
    assert targets.difference == pytest.approx((-0.12, -0.15))


def test_thesis_targets_are_table_6_4():
    t = C.THESIS_HEAD_TARGETS
    assert t.upright == (-0.0643, 0.8592)
    assert t.crouched == pytest.approx((-0.1790, 0.7092), abs=1e-12)  # Table 6.4's crouching row


def test_blending_matches_hand_computed_values():
    predicted = np.array([[-0.06, 0.86]] * 6)  # the network keeps walking upright
    desired = C.desired_head_trajectory(True, C.THESIS_HEAD_TARGETS)
    out = C.blend_head(predicted, desired)
    np.testing.assert_allclose(out[:, 1], 0.86 + W * (0.7092 - 0.86), atol=1e-7)
    np.testing.assert_allclose(out[:, 0], -0.06 + W * (-0.1790 + 0.06), atol=1e-7)
    assert out[2, 1] == pytest.approx(0.86 - 0.2529822 * 0.1508, abs=1e-7)  # 0.8218503
    np.testing.assert_allclose(C.blend_head(predicted, desired, tau=1.0)[:, 1], 0.86 - 0.1508 * np.arange(6) / 5)
    assert C.TAU_H == 1.5


def test_head_window_stacks_past_and_blended_future():
    targets = C.HeadTargets(upright=(0.0, 0.8), crouched=(-0.1, 0.6))
    past = np.column_stack([np.zeros(6), np.linspace(0.9, 0.8, 6)])
    H = C.head_window(past, np.tile([0.0, 0.8], (6, 1)), True, targets)
    assert H.shape == (12, 2)
    np.testing.assert_array_equal(H[:6], past)
    np.testing.assert_allclose(H[6:, 1], 0.8 - 0.2 * W, atol=1e-7)
    np.testing.assert_allclose(H[6:, 0], -0.1 * W, atol=1e-7)
    np.testing.assert_allclose(C.head_window(past, np.tile([0.0, 0.8], (6, 1)), False, targets)[6:],
                               np.tile([0.0, 0.8], (6, 1)), atol=1e-15)


def test_targets_from_a_dataset_and_metadata_round_trip():
    class Fake:
        def head_targets(self):
            return {"upright": np.array([-0.02, 0.85]), "crouched": np.array([-0.15, 0.70]),
                    "difference": np.array([-0.13, -0.15])}

    t = C.HeadTargets.from_dataset(Fake())
    assert t.crouched == pytest.approx((-0.15, 0.70))
    assert C.HeadTargets(**t.to_dict()) == t


def test_bad_input_gives_clear_errors():
    targets = C.THESIS_HEAD_TARGETS
    with pytest.raises(TypeError, match="crouch must be True or False"):
        C.desired_head_trajectory("yes", targets)
    with pytest.raises(TypeError, match="targets must be a HeadTargets"):
        C.desired_head_trajectory(True, (0.0, 0.8))
    with pytest.raises(ValueError, match="n_points must be a positive integer"):
        C.desired_head_trajectory(True, targets, n_points=0)
    with pytest.raises(ValueError, match="upright must have shape"):
        C.HeadTargets(upright=(0.0,), crouched=(0.0, 0.7))
    with pytest.raises(ValueError, match="desired must have shape"):
        C.blend_head(np.zeros((6, 2)), np.zeros((5, 2)))
    with pytest.raises(ValueError, match="tau"):
        C.blend_head(np.zeros((6, 2)), np.zeros((6, 2)), tau=0.0)
    with pytest.raises(ValueError, match="past must have shape"):
        C.head_window(np.zeros((5, 2)), np.zeros((6, 2)), True, targets)
