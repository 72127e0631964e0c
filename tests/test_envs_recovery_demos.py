"""Searched recoveries as demonstrations (adherent_lite.envs.recovery_demos): draws, files, resume, DAgger, cloning."""

import io
from pathlib import Path

import numpy as np
import pytest

from adherent_lite.envs import recovery_demos as rd
from adherent_lite.envs.evaluation import trial_seeds
from adherent_lite.envs.policies import load_pretrained_push_policy
from adherent_lite.envs.recovery_search import CEMSettings

TINY = CEMSettings(population=2, elites=1, iterations=1, horizon=0.16)
SHORT = dict(settings=TINY, persist_iterations=0, push_time=0.12, check_time=0.4)
SHIPPED = Path(__file__).resolve().parents[1] / "data" / "push_recovery" / "push_recovery_policy.pt"


def test_drawn_pushes_are_seeded_in_range_and_apart_from_the_evaluation_seeds():
    a, b = rd.demo_trials(50, seed=3), rd.demo_trials(50, seed=3)
    assert a == b and a != rd.demo_trials(50, seed=4)
    mags, angles = np.array([t["magnitude"] for t in a]), np.array([t["angle"] for t in a])
    assert mags.min() >= 150 and mags.max() <= 220 and angles.min() >= 0 and angles.max() < 2 * np.pi
    assert angles.std() > 1.0  # spread over the circle
    seeds = {t["seed"] for t in rd.demo_trials(200)}
    assert not seeds & set(trial_seeds(200, 200) + trial_seeds(0, 200))
    for bad in [(200.0, 100.0), (-1.0, 10.0)]:
        with pytest.raises(ValueError, match="magnitudes"):
            rd.demo_trials(3, magnitudes=bad)
    with pytest.raises(ValueError, match="trials"):
        rd.demo_trials(0)


def test_demos_are_written_resumed_and_read_back(tmp_path, monkeypatch):
    demos = rd.record_recovery_demos(tmp_path, 2, magnitudes=(30.0, 40.0), jobs=1, **SHORT)
    steps = int(round((0.4 - 0.12) / 0.04))
    assert demos.trials == demos.stood == 2 and demos.success.all()
    assert demos.observations.shape == (2 * (steps - 1), 62) and demos.actions.shape == (2 * (steps - 1), 23)
    whole = rd.load_recovery_demos(tmp_path, skip_steps=0)
    np.testing.assert_array_equal(whole.observations[1:steps], demos.observations[:steps - 1])
    with np.load(tmp_path / "demo_00000.npz") as f:
        np.testing.assert_array_equal(f["actions"], f["executed"])  # no student: the search acted
        assert f["magnitude"] == pytest.approx(demos.magnitudes[0])

    assert rd.replay_sensitivity(tmp_path, 0.0) == (2, 2)  # replayed in its own protocol, each stands again
    calls = []

    def fake_replay(magnitude, angle, actions, action_noise, noise_steps, noise_seed, seed, **protocol):
        calls.append((magnitude, seed, action_noise, noise_steps, noise_seed, protocol["push_time"],
                      protocol["check_time"]))
        return noise_seed == 0, None

    monkeypatch.setattr(rd, "replay_recovery", fake_replay)
    assert rd.replay_sensitivity(tmp_path, 0.1, noise_steps=3, noise_seeds=2, trials=1) == (1, 2)
    assert calls == [(demos.magnitudes[0], rd.demo_trials(1)[0]["seed"], 0.1, 3, k, 0.12, 0.4) for k in (0, 1)]
    monkeypatch.undo()
    with pytest.raises(FileNotFoundError, match="no stood"):
        rd.replay_sensitivity(tmp_path / "none", 0.1)

    def never(job):
        raise AssertionError("finished trials must not be searched again")

    monkeypatch.setattr(rd, "_record", never)
    again = rd.record_recovery_demos(tmp_path, 2, magnitudes=(30.0, 40.0), **SHORT)
    np.testing.assert_array_equal(again.observations, demos.observations)


def test_a_student_acts_while_the_search_labels(tmp_path):
    rd.record_recovery_demos(tmp_path, 1, magnitudes=(30.0, 30.0), student=SHIPPED, **SHORT)
    with np.load(tmp_path / "demo_00000.npz") as f:
        obs, executed, labels = f["observations"].astype(float), f["executed"], f["actions"]
    student = load_pretrained_push_policy(SHIPPED)
    np.testing.assert_allclose(executed, student.predict(obs), atol=1e-5)
    assert not np.allclose(labels, executed)
    with pytest.raises(FileNotFoundError):
        rd.record_recovery_demos(tmp_path / "x", 1, student=tmp_path / "missing.pt", **SHORT)


def test_malformed_or_missing_demos_are_rejected(tmp_path):
    with pytest.raises(FileNotFoundError, match="no demo"):
        rd.load_recovery_demos(tmp_path)
    buf = io.BytesIO()
    np.savez(buf, observations=np.zeros((3, 62)))
    (tmp_path / "demo_00000.npz").write_bytes(buf.getvalue())
    with pytest.raises(ValueError, match="not a recovery demonstration"):
        rd.load_recovery_demos(tmp_path)
    fields = {k: 0.0 for k in rd.KEYS}
    buf = io.BytesIO()
    np.savez(buf, **{**fields, "observations": np.zeros((3, 62)), "actions": np.zeros((2, 23)), "success": True})
    (tmp_path / "demo_00000.npz").write_bytes(buf.getvalue())
    with pytest.raises(ValueError, match="do not pair up"):
        rd.load_recovery_demos(tmp_path)


def test_cloning_fits_the_demonstrations_and_rejects_bad_input(tmp_path):
    rng = np.random.default_rng(0)
    base = load_pretrained_push_policy(SHIPPED)
    obs = np.clip(rng.normal(0, 0.3, (64, 62)), -1, 1)
    target = np.clip(base.predict(obs) + 0.5, -np.pi, np.pi)  # a shifted teacher the base does not follow
    demos = rd.RecoveryDemos(obs, target, 1, 1, np.array([200.0]), np.array([0.0]), np.array([True]))
    info = rd.clone_recovery_policy(demos, tmp_path / "p.pt", base=SHIPPED, posture_states=0, epochs=40, seed=0)
    cloned = load_pretrained_push_policy(tmp_path / "p.pt")
    before, after = (np.mean((p.predict(obs) - target) ** 2) for p in (base, cloned))
    assert after < 0.1 * before and info["final_mse"] == pytest.approx(cloned.metadata["final_mse"])
    again = rd.clone_recovery_policy(demos, tmp_path / "q.pt", base=SHIPPED, posture_states=0, epochs=40, seed=0)
    assert again["final_mse"] == info["final_mse"]  # seeded
    with pytest.raises(TypeError, match="RecoveryDemos"):
        rd.clone_recovery_policy((obs, target), tmp_path / "r.pt", base=SHIPPED)
    empty = rd.RecoveryDemos(np.zeros((0, 62)), np.zeros((0, 23)), 1, 0, np.array([200.0]), np.array([0.0]),
                             np.array([False]))
    with pytest.raises(ValueError, match="no pairs"):
        rd.clone_recovery_policy(empty, tmp_path / "r.pt", base=SHIPPED)


def test_a_feedback_policy_is_recorded_in_the_same_protocol_as_the_control(tmp_path, monkeypatch):
    from adherent_lite.envs import PostureReturnPolicy
    from adherent_lite.envs.push_protocol import policy_recovery

    short = dict(push_time=0.12, check_time=0.6)
    calm = policy_recovery(PostureReturnPolicy(10.0), 60.0, 0.0, **short)
    steps = int(round((0.6 - 0.12) / 0.04))
    assert calm.success and calm.actions.shape == (steps, 23) and np.array_equal(calm.actions, calm.planned)
    assert calm.observations.shape == (steps + 1, 62) and calm.rollouts == 0
    np.testing.assert_allclose(calm.actions, PostureReturnPolicy(10.0).predict(calm.observations[:-1]), atol=1e-12)
    knocked = policy_recovery(PostureReturnPolicy(10.0), 700.0, 0.0, push_time=0.12, check_time=3.0)
    assert not knocked.success and 0.12 < knocked.fall_time < 3.0
    with pytest.raises(TypeError, match="predict"):
        policy_recovery("posture", 60.0, 0.0, **short)
    monkeypatch.setattr(rd, "PROTOCOL", {**rd.PROTOCOL, **short})
    demos = rd.record_policy_demos(PostureReturnPolicy(10.0), tmp_path, 60.0, directions=2)
    assert demos.trials == demos.stood == 2 and len(demos.observations) == 2 * (steps - 1)
    assert rd.replay_sensitivity(tmp_path, 0.0) == (2, 2)
    # in two processes: the same recordings and replays
    again = rd.record_policy_demos(PostureReturnPolicy(10.0), tmp_path / "two", 60.0, directions=2, workers=2)
    assert np.array_equal(again.observations, demos.observations) and np.array_equal(again.actions, demos.actions)
    assert rd.replay_sensitivity(tmp_path / "two", 0.2, noise_seeds=2, workers=2) == rd.replay_sensitivity(
        tmp_path, 0.2, noise_seeds=2)
