"""The synthetic human-walking generator: determinism, skeleton size, non-sliding flat stance feet,
gait numbers in human ranges, and the qualitative features the thesis data have (sway, bob,
counter-phase arms, counter-rotating torso, steady head, stops, crouch transitions)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from adherent_lite.mocap import read_bvh
from adherent_lite.mocap.synth import (KINDS, dataset_plan, dataset_summary, generate_clip, generate_dataset,
                                       joystick_commands, synth_mocap_main)

FEET = ("LeftFoot", "RightFoot")


@pytest.fixture(scope="module")
def clips():
    return {kind: generate_clip(kind, duration=40.0, seed=11) for kind in KINDS}


def test_deterministic_for_a_seed():
    a, b = generate_clip("mixed", 12.0, seed=7), generate_clip("mixed", 12.0, seed=7)
    np.testing.assert_array_equal(a.motion.positions, b.motion.positions)
    c = generate_clip("mixed", 12.0, seed=8)
    assert np.abs(c.motion.positions - a.motion.positions).max() > 0.1


def test_skeleton_is_human_sized(clips):
    m = clips["forward"].motion
    standing = m.positions[0]
    height = standing[m.index("Head_End"), 2] - min(standing[m.index("LeftToe_End"), 2], 0.0)
    assert 1.70 <= height <= 1.80
    assert m.frame_rate == pytest.approx(60.0)


@pytest.mark.parametrize("kind", KINDS)
def test_stance_feet_are_flat_and_do_not_slide(clips, kind):
    clip = clips[kind]
    m = clip.motion
    for side, foot in enumerate(FEET):
        flat = clip.flat[:, side]
        R = m.orientation(foot)[flat]
        assert np.max(np.abs(R[:, 2, 2] - 1.0)) < 1e-9, "stance foot not level"
        p = m.position(foot)
        runs = np.split(np.flatnonzero(flat), np.flatnonzero(np.diff(np.flatnonzero(flat)) > 1) + 1)
        for run in runs:
            assert np.max(np.abs(p[run] - p[run[0]])) < 1e-9, "flat stance foot moved"
        # heel rise: the foot pivots on its ball, which stays put
        pivot = clip.contact[:, side] & ~flat
        ball = m.position(foot.replace("Foot", "Toe"))
        runs = np.split(np.flatnonzero(pivot), np.flatnonzero(np.diff(np.flatnonzero(pivot)) > 1) + 1)
        for run in runs:
            if run.size:
                assert np.max(np.abs(ball[run] - ball[run[0]])) < 1e-9
        # nothing of the foot goes through the floor
        for point in (foot.replace("Foot", "Toe_End"), foot.replace("Foot", "Toe")):
            assert m.position(point)[:, 2].min() > -1e-3


def test_forward_gait_numbers_are_human(clips):
    clip = clips["forward"]
    s = clip.stats
    assert 0.3 <= s["step_length_m"] <= 0.85  # all steps, including those of stops and restarts
    assert 75 <= s["cadence_spm"] <= 125
    assert 0.18 <= s["double_support"] <= 0.35
    assert 0.10 <= s["step_width_m"] <= 0.20
    # at a brisk commanded pace (>= 1.1 m/s) steps are ~0.7 m at ~105-120 steps/min, as for people
    brisk = generate_clip("forward", duration=120.0, seed=1)
    steps = brisk.footsteps
    speed = np.linalg.norm(brisk.commands.velocity, axis=1)
    fast = [k for k in range(1, len(steps)) if speed[int(steps[k]["t"] * 60) - 30:int(steps[k]["t"] * 60)].min() > 1.1]
    assert len(fast) >= 5
    d = np.array([[steps[k]["x"] - steps[k - 1]["x"], steps[k]["y"] - steps[k - 1]["y"]] for k in fast])
    dt = np.array([steps[k]["t"] - steps[k - 1]["t"] for k in fast])
    length = np.sqrt(np.maximum(np.sum(d**2, axis=1) - 0.14**2, 0.0))
    assert 0.6 <= np.median(length) <= 0.85
    assert 100 <= 60.0 / np.median(dt) <= 125
    assert clips["backward"].stats["step_length_m"] < s["step_length_m"]
    assert clips["side"].stats["step_width_m"] > 0.2  # side steps open the feet
    assert s["ik_clipped_frames"] == 0


def pelvis_frame(m, vec):
    """Express world vectors (N, 3) in the yaw-only frame of the pelvis."""
    R = m.orientation("Pelvis")
    yaw = np.arctan2(R[:, 1, 0], R[:, 0, 0])
    c, s = np.cos(yaw), np.sin(yaw)
    return np.stack([c * vec[:, 0] + s * vec[:, 1], -s * vec[:, 0] + c * vec[:, 1], vec[:, 2]], axis=1)


def test_pelvis_bob_sway_and_counter_phase_arms(clips):
    clip = clips["forward"]
    m = clip.motion
    walking = ~clip.standing
    z = m.position("Pelvis")[walking, 2]
    assert 0.02 <= np.percentile(z, 95) - np.percentile(z, 5) <= 0.10  # vertical bob
    # lateral sway toward the stance foot: pelvis offset from the feet midpoint, in the pelvis frame
    mid = 0.5 * (m.position("LeftFoot") + m.position("RightFoot"))
    lateral = pelvis_frame(m, m.position("Pelvis") - mid)[walking, 1]
    assert 0.01 <= np.std(lateral) <= 0.06
    left_ahead = pelvis_frame(m, m.position("LeftFoot") - m.position("RightFoot"))[walking, 0]
    arm = pelvis_frame(m, m.position("LeftHand") - m.position("LeftUpperArm"))[walking, 0]
    assert np.corrcoef(left_ahead, arm)[0, 1] < -0.8  # left arm forward when the right foot is


def yaw_of(R):
    return np.unwrap(np.arctan2(R[:, 1, 0], R[:, 0, 0]))


def test_torso_counter_rotates_and_head_is_steady(clips):
    m = clips["forward"].motion
    head, pelvis, thorax = (yaw_of(m.orientation(s)) for s in ("Head", "Pelvis", "T8"))
    assert np.corrcoef(pelvis - head, thorax - head)[0, 1] < -0.5
    rate = lambda a: np.abs(np.diff(a)).mean()
    assert rate(head) < 0.5 * rate(pelvis)
    tilt = np.arccos(np.clip(m.orientation("Head")[:, 2, 2], -1, 1))
    assert np.degrees(tilt).max() < 12.0


def test_knee_and_hip_flex_like_walking(clips):
    m = clips["forward"].motion
    walking = ~clips["forward"].standing
    rel = np.einsum("nba,nbc->nac", m.orientation("LeftUpperLeg"), m.orientation("LeftLowerLeg"))
    knee = np.degrees(np.arctan2(rel[:, 0, 2], rel[:, 2, 2]))[walking]  # shank behind thigh = flexion
    assert 45 <= knee.max() <= 80 and knee.min() > -1.0
    hip = pelvis_frame(m, m.position("LeftLowerLeg") - m.position("LeftUpperLeg"))
    flex = np.degrees(np.arctan2(hip[:, 0], -hip[:, 2]))[walking]
    assert flex.max() > 15 and flex.min() < -5


def test_stops_and_crouch_transitions():
    plain = generate_clip("mixed", 60.0, seed=2)
    assert plain.n_stops >= 2 and plain.n_transitions == 0
    crouched = generate_clip("forward", 60.0, seed=2, crouched=True)
    assert crouched.n_transitions >= 4
    low = crouched.commands.crouch > 0.8
    up = crouched.commands.crouch < 0.05
    z = crouched.motion.position("Pelvis")[:, 2]
    assert z[low].mean() < z[up].mean() - 0.08
    head_x = pelvis_frame(crouched.motion, crouched.motion.position("Head") - crouched.motion.position("Pelvis"))[:, 0]
    assert head_x[low].mean() > head_x[up].mean() + 0.1  # leaning forward when crouched


def test_crouched_walking_looks_like_people_crouch_walking():
    """Crouched vs upright walking frames of one clip: knees and hips flex more, the trunk leans
    forward, the head is lower, steps are shorter and slower; transitions take >= 0.5 s (Table 6.1)."""
    clip = generate_clip("forward", 120.0, seed=0, crouched=True)
    m, c, walking = clip.motion, clip.commands.crouch, ~clip.standing
    low, up = walking & (c > 0.55), walking & (c < 0.05)
    rel = np.einsum("nba,nbc->nac", m.orientation("LeftUpperLeg"), m.orientation("LeftLowerLeg"))
    knee = np.degrees(np.arctan2(rel[:, 0, 2], rel[:, 2, 2]))
    thigh = pelvis_frame(m, m.position("LeftLowerLeg") - m.position("LeftUpperLeg"))
    hip = np.degrees(np.arctan2(thigh[:, 0], -thigh[:, 2]))
    trunk = np.degrees(np.arccos(m.orientation("T8")[:, 2, 2]))
    assert knee[low].mean() > knee[up].mean() + 30 and hip[low].mean() > hip[up].mean() + 20
    assert trunk[low].mean() > 30 > 15 > trunk[up].mean()
    head = m.position("Head")[:, 2]
    assert head[up].mean() - head[low].mean() > 0.2  # the robot's head then drops ~0.15 m (test_mann_head)
    steps = clip.footsteps
    t = np.array([s["t"] for s in steps])
    gap = np.linalg.norm(np.diff([[s["x"], s["y"]] for s in steps], axis=0), axis=1)
    frame = np.minimum((t[1:] * 60).astype(int), m.n_frames - 1)
    bout = np.diff(t) < 1.0
    for crouched in (c[frame] > 0.55, c[frame] < 0.05):
        assert (bout & crouched).sum() >= 20
    short, long_ = (gap[bout & sel].mean() for sel in (c[frame] > 0.55, c[frame] < 0.05))
    assert short < 0.9 * long_
    speed = np.linalg.norm(clip.commands.velocity, axis=1)
    assert speed[low].mean() < 0.85 * speed[up].mean()
    # every change of crouch level takes >= 0.5 s from 10 % to 90 % of the way (thesis §6.3.2)
    moving = np.abs(np.diff(c)) > 1e-4
    runs = np.split(np.flatnonzero(moving), np.flatnonzero(np.diff(np.flatnonzero(moving)) > 1) + 1)
    assert len(runs) >= 6
    for run in runs:
        a, b = c[run[0]], c[run[-1] + 1]
        f = (c[run[0]:run[-1] + 2] - a) / (b - a)
        if abs(b - a) > 0.3 and np.all(np.diff(f) > -1e-9):  # one monotonic transition
            assert (np.argmax(f >= 0.9) - np.argmax(f >= 0.1)) / 60.0 >= 0.5


def test_directions_of_travel(clips):
    def travel(kind):
        m = clips[kind].motion
        d = np.gradient(m.position("Pelvis"), m.t, axis=0)
        v = pelvis_frame(m, d)
        return v[np.linalg.norm(v[:, :2], axis=1) > 0.2, :2]
    assert np.median(travel("forward")[:, 0]) > 0.4
    assert np.median(travel("backward")[:, 0]) < -0.2
    side = travel("side")
    assert np.median(np.abs(side[:, 1])) > 2 * np.median(np.abs(side[:, 0]))
    diag = travel("diagonal")
    assert np.median(np.abs(diag[:, 0])) > 0.1 and np.median(np.abs(diag[:, 1])) > 0.1


def test_commands_validation():
    rng = np.random.default_rng(0)
    with pytest.raises(ValueError, match="kind must be one of"):
        joystick_commands("running", 10.0, rng)
    with pytest.raises(ValueError, match="duration"):
        joystick_commands("forward", 1.0, rng)
    with pytest.raises(TypeError, match="Generator"):
        joystick_commands("forward", 10.0, 0)
    with pytest.raises(TypeError, match="seed"):
        generate_clip("forward", 10.0, seed=1.5)
    with pytest.raises(ValueError, match="height"):
        generate_clip("forward", 10.0, height=3.0)


def test_dataset_files_summary_and_cli(tmp_path, capsys):
    plan = dataset_plan(scale=0.01)
    assert len(plan) == 10 and plan[4][0] == "mixed" and plan[4][2] == pytest.approx(18.288)
    paths = generate_dataset(tmp_path / "ds", seed=1, scale=0.005, crouching=False, progress=False)
    assert [p.name for p in paths] == [f"{k}.bvh" for k in KINDS]
    rows = dataset_summary(paths)
    assert rows[0]["datapoints"] == read_bvh(paths[0]).n_frames
    assert json.loads(paths[0].with_suffix(".json").read_text())["seed"] == 1
    assert synth_mocap_main(["--clip", "side", "--duration", "6", "--out", str(tmp_path / "one.bvh")]) == 0
    assert read_bvh(tmp_path / "one.bvh").n_frames == 360
    assert "wrote" in capsys.readouterr().out


def test_the_shipped_sample_regenerates(tmp_path):
    """The command in data/README.md reproduces the shipped clip (to the BVH text precision)."""
    from adherent_lite import data_path

    shipped = data_path("mocap", "synthetic_mixed_seed0.bvh")
    assert synth_mocap_main(["--clip", "mixed", "--duration", "20", "--seed", "0", "--out", str(tmp_path / "s.bvh")]) == 0
    new, old = read_bvh(tmp_path / "s.bvh"), read_bvh(shipped)
    assert new.names == old.names and new.n_frames == old.n_frames
    np.testing.assert_allclose(new.positions, old.positions, atol=1e-5)
    np.testing.assert_allclose(new.orientations, old.orientations, atol=1e-5)
    assert shipped.stat().st_size < 2_000_000
