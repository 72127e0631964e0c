"""The unseen reference windup of the push-recovery environment and its anti-windup window."""

import numpy as np
import pytest

from adherent_lite.envs import PostureReturnPolicy, evaluate_standing
from adherent_lite.envs.push_recovery import ACTION_REPEAT
from adherent_lite.envs.windup import reference_gaps, steady_command_gaps


def test_steady_command_winds_the_reference_up_and_the_window_bounds_it():
    free = steady_command_gaps("l_hip_roll", -0.1, duration=4.0)
    assert not free.fell and free.times[-1] == pytest.approx(4.0) and free.gaps.shape == (100, 23)
    j = free.joint_names.index("l_hip_roll")
    # Integrated 0.1 rad/s for 4 s is 0.4 rad of reference; the joint follows only the first few degrees.
    assert free.gaps[-1, j] < np.deg2rad(-15.0) and free.worst_joint() == "l_hip_roll"
    assert free.gaps[49, j] < free.gaps[24, j] - 0.05              # growing (until the reference hits the joint limit)
    bounded = steady_command_gaps("l_hip_roll", -0.1, duration=4.0, reference_window=0.1)
    assert bounded.max_gap.max() <= 0.1 + 0.1 * ACTION_REPEAT * 1e-3 + 1e-9
    assert bounded.gaps[-1, j] < -0.09
    # Without the command nothing winds up (the gap that carries the gravity load is about 1 deg).
    assert steady_command_gaps("l_hip_roll", 0.0, duration=1.0).max_gap.max() < np.deg2rad(2.0)  # gravity load only


def test_reference_gaps_follow_the_standing_episode():
    policy = PostureReturnPolicy(10.0)
    g = reference_gaps(policy, episode_length=1.0, seed=3, episode=1)
    st = evaluate_standing(policy, episodes=2, episode_length=1.0, seed=3, progress=False)
    assert g.fell == (not st.success[1])
    if g.fell:
        assert g.times[-1] == pytest.approx(st.fall_times[1])
    else:
        assert g.times[-1] == pytest.approx(1.0)
    np.testing.assert_array_equal(reference_gaps(policy, 1.0, seed=3, episode=1).gaps, g.gaps)  # deterministic


def test_bad_inputs():
    with pytest.raises(ValueError, match="unknown controlled joint 'l_wrist_yaw'"):
        steady_command_gaps("l_wrist_yaw", 0.1)
    with pytest.raises(ValueError, match="velocity"):
        steady_command_gaps("l_hip_roll", float("nan"))
    with pytest.raises(ValueError, match="duration"):
        steady_command_gaps("l_hip_roll", 0.1, duration=0.0)
    with pytest.raises(ValueError, match="reference_window"):
        steady_command_gaps("l_hip_roll", 0.1, reference_window=-1.0)
    with pytest.raises(ValueError, match="episode must be >= 0"):
        reference_gaps(PostureReturnPolicy(10.0), 1.0, episode=-1)
