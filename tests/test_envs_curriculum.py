"""PushRecoveryEnv.configure and the adaptive training curriculum."""

import csv
from types import SimpleNamespace

import numpy as np
import pytest

from adherent_lite.envs import PushRecoveryEnv
from adherent_lite.envs.curriculum import LEVEL_KEY, Curriculum, target_config
from adherent_lite.envs.push_recovery import AGENT_DT, PushRecoveryConfig


@pytest.fixture(scope="module")
def env():
    e = PushRecoveryEnv(randomize=False, episode_length=30.0)
    yield e
    e.close()


def test_configure_applies_from_the_next_reset(env):
    ctrl = env.robot.joint_indices("controlled")
    env.configure(joint_position_std=0.0, joint_velocity_std=0.0, push_magnitude=0.0)
    env.reset(seed=3)
    _, s, nu, _ = env.state()
    np.testing.assert_allclose(s[ctrl], env.postural[ctrl], atol=1e-9)
    np.testing.assert_allclose(nu[6:], 0.0, atol=1e-9)
    assert env.pushes == []
    env.configure(joint_position_std=np.deg2rad(10.0), push_magnitude=150.0)
    env.reset(seed=3)
    _, s, _, _ = env.state()
    assert np.abs(s[ctrl] - env.postural[ctrl]).max() > np.deg2rad(2.0)
    assert env.pushes and all(p.magnitude == pytest.approx(150.0) for p in env.pushes)


def test_configure_rejects_bad_changes(env):
    before = env.config
    with pytest.raises(ValueError, match="joint_position_std"):
        env.configure(joint_position_std=-1.0)
    with pytest.raises(ValueError, match="fixed at construction"):
        env.configure(gains={"legs": (1.0, 0.1)})
    with pytest.raises(ValueError, match="unknown options"):
        env.configure(joint_noise=1.0)
    assert env.config is before


def test_settings_scale_the_target():
    target = target_config({"push_magnitude": 300.0})
    c = Curriculum(target=target)
    assert c.settings(0.0) == {"joint_position_std": 0.0, "joint_velocity_std": 0.0, "push_magnitude": 0.0}
    full = c.settings(1.0)
    assert full["push_magnitude"] == 300.0
    assert full["joint_position_std"] == pytest.approx(np.deg2rad(10.0))
    assert full["joint_velocity_std"] == pytest.approx(np.deg2rad(90.0))
    assert c.settings(0.5)["push_magnitude"] == 150.0


class _Envs:
    def __init__(self):
        self.calls = []

    def call(self, name, **kwargs):
        self.calls.append((name, kwargs))


def _row(seconds):
    return {"ep_length_mean": seconds / AGENT_DT}


def test_promotion_needs_long_episodes_and_patience():
    ppo = SimpleNamespace(rollouts=SimpleNamespace(envs=_Envs()))
    c = Curriculum(start=0.5, step=0.25, promote_length=4.0, patience=2)
    assert c(ppo, _row(10.0)) == {LEVEL_KEY: 0.5}  # long enough, but only one iteration at the level
    assert c(ppo, _row(10.0)) == {LEVEL_KEY: 0.75}
    assert ppo.rollouts.envs.calls == [("configure", c.settings(0.75))]
    assert c(ppo, _row(3.9)) == {LEVEL_KEY: 0.75}  # too short
    assert c(ppo, {"ep_length_mean": float("nan")}) == {LEVEL_KEY: 0.75}  # no finished episode yet
    assert c(ppo, _row(5.0)) == {LEVEL_KEY: 1.0}
    for _ in range(5):
        assert c(ppo, _row(150.0)) == {LEVEL_KEY: 1.0}  # never above 1
    assert len(ppo.rollouts.envs.calls) == 2


def test_restore_takes_the_level_from_the_log():
    c = Curriculum(start=0.25)
    assert c.restore([{"x": 1}]) == 0.25  # a log without curriculum keeps the start level
    history = [{LEVEL_KEY: 0.25}, {LEVEL_KEY: 0.375}, {LEVEL_KEY: 0.375}, {LEVEL_KEY: 0.375}]
    assert c.restore(history) == 0.375 and c.iterations_at_level == 3


@pytest.mark.parametrize("kwargs, match", [
    ({"start": 1.5}, "start"), ({"step": 0.0}, "step"), ({"promote_length": -1.0}, "promote_length"),
    ({"patience": 0}, "patience"), ({"target": {"push_magnitude": 1}}, "PushRecoveryConfig"),
    ({"start": float("nan")}, "start"),
])
def test_curriculum_rejects_bad_parameters(kwargs, match):
    with pytest.raises((ValueError, TypeError), match=match):
        Curriculum(**kwargs)


def test_target_config_rejects_unknown_options():
    assert isinstance(target_config(None), PushRecoveryConfig)
    with pytest.raises(TypeError, match="bogus"):
        target_config({"bogus": 1})


def test_training_with_curriculum_logs_the_level_and_resumes(tmp_path):
    from adherent_lite.envs.training import train_push_recovery

    kw = dict(n_envs=1, seed=0, env_kwargs={"episode_length": 0.2}, batch_size=10, minibatch_size=10, n_epochs=1,
              hidden=(8,), value_hidden=(8,), progress=False)
    # Episodes of 0.2 s are "long enough" for a 0.1 s threshold: the level rises every iteration.
    curriculum = Curriculum(start=0.0, step=0.5, promote_length=0.1, patience=1)
    ppo = train_push_recovery(tmp_path, total_timesteps=20, curriculum=curriculum, **kw)
    levels = [float(r[LEVEL_KEY]) for r in csv.DictReader((tmp_path / "progress.csv").open())]
    assert levels == [0.5, 1.0]
    assert ppo.rollouts.envs.get_attr("config")[0].push_magnitude == 200.0
    ppo.close()
    resumed = Curriculum(start=0.0, step=0.5, promote_length=0.1, patience=1)
    ppo = train_push_recovery(tmp_path, total_timesteps=30, resume=True, curriculum=resumed, **kw)
    assert resumed.level == 1.0
    assert ppo.rollouts.envs.get_attr("config")[0].joint_position_std == pytest.approx(np.deg2rad(10.0))
    ppo.close()
    with pytest.raises(TypeError, match="curriculum"):
        train_push_recovery(tmp_path / "bad", total_timesteps=10, curriculum="yes", **kw)


def test_cli_train_push_passes_the_recipe(monkeypatch, tmp_path, capsys):
    from adherent_lite import cli
    from adherent_lite.envs import training

    calls = []

    class _Done:
        num_timesteps = 0

        def close(self):
            pass

    def fake(out, **kwargs):
        calls.append((out, kwargs))
        return _Done()

    monkeypatch.setattr(training, "train_push_recovery", fake)
    out = str(tmp_path)
    assert cli.main(["train-push", "--out", out, "--envs", "2", "--curriculum", "--normalize-obs",
                     "--log-std-init", "-2.3", "--steps", "1000"]) == 0
    no_extras = dict(warm_start=None, ray_address=None, n_workers=None)
    assert calls[-1] == (out, dict(total_timesteps=1000, n_envs=2, seed=0, resume=False, curriculum=True,
                                   normalize_obs=True, log_std_init=-2.3, **no_extras))
    # On --resume the network-shaping options are dropped (with a message); the objective may change.
    assert cli.main(["train-push", "--out", out, "--resume", "--normalize-obs", "--objective", "clip"]) == 0
    assert calls[-1][1] == dict(total_timesteps=20_000_000, n_envs=None, seed=0, resume=True, curriculum=None,
                                objective="clip", **no_extras)
    assert cli.main(["train-push", "--out", out, "--resume", "--gae-lambda", "0.95"]) == 0
    assert calls[-1][1]["lam"] == 0.95
    assert cli.main(["train-push", "--out", out, "--resume", "--noise-beta", "1"]) == 0
    assert calls[-1][1]["noise_beta"] == 1.0
    assert cli.main(["train-push", "--out", out, "--ray", "local", "--workers", "3", "--steps", "10"]) == 0
    assert calls[-1][1]["ray_address"] == "local" and calls[-1][1]["n_workers"] == 3
    assert "ignored" in capsys.readouterr().err
    # Episode length and push force reach the environments (also on --resume: checkpoints do not keep them).
    assert cli.main(["train-push", "--out", out, "--resume", "--episode-length", "6", "--push-magnitude", "0",
                     "--exploration-std", "0.08"]) == 0
    assert calls[-1][1]["env_kwargs"] == dict(episode_length=6.0, push_magnitude=0.0)
    assert calls[-1][1]["exploration_std"] == 0.08
    assert cli.main(["train-push", "--out", out, "--resume", "--reference-window", "0.35"]) == 0
    assert calls[-1][1]["env_kwargs"] == dict(reference_window=0.35)
    n = len(calls)
    assert cli.main(["train-push", "--out", out, "--episode-length", "0"]) == 2
    assert cli.main(["train-push", "--out", out, "--push-magnitude", "-5"]) == 2
    assert cli.main(["train-push", "--out", out, "--exploration-std", "0"]) == 2
    assert cli.main(["train-push", "--out", out, "--exploration-std", "inf"]) == 2
    assert cli.main(["train-push", "--out", out, "--gae-lambda", "1.5"]) == 2
    assert cli.main(["train-push", "--out", out, "--reference-window", "0"]) == 2
    assert cli.main(["train-push", "--out", out, "--gae-lambda", "nan"]) == 2
    assert cli.main(["train-push", "--out", out, "--noise-beta", "-1"]) == 2
    assert cli.main(["train-push", "--out", out, "--noise-beta", "nan"]) == 2
    err = capsys.readouterr().err
    assert "episode_length must be a finite number > 0" in err and "push_magnitude must be" in err
    assert "--exploration-std must be a finite number > 0" in err
    assert "--gae-lambda must be in [0, 1]" in err
    assert "--noise-beta must be in [0, 3]" in err
    assert "reference_window must be None or a finite number > 0" in err
    assert len(calls) == n
