"""export_checkpoint: a PPO checkpoint turned into the shipped files, checked against the PPO itself."""

import csv
import json

import numpy as np
import pytest
import torch

from adherent_lite.envs import PushRecoveryEnv, load_pretrained_push_policy, load_push_policy
from adherent_lite.envs.training import export_checkpoint


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    from adherent_lite.rl import PPO

    ppo = PPO(lambda: PushRecoveryEnv(pushes=False, episode_length=0.2), n_envs=1, batch_size=10, minibatch_size=10,
              n_epochs=1, hidden=(8,), activation="relu", normalize_obs=True, seed=0)
    ppo.learn(20, progress=False)
    path = tmp_path_factory.mktemp("run") / "checkpoint.pt"
    ppo.save(path)
    yield ppo, path
    ppo.close()


def test_export_matches_the_trainer(trained, tmp_path, monkeypatch):
    ppo, path = trained
    out = tmp_path / "push_recovery"
    info = export_checkpoint(path, out, env_kwargs={"episode_length": 0.2})
    for name in ("checkpoint.pt", "push_recovery_policy.pt", "push_recovery_policy_obs.npz", "progress.csv",
                 "train_info.json"):
        assert (out / name).is_file(), name
    assert info["total_timesteps"] == ppo.num_timesteps == 20 and info["iterations"] == 2
    assert json.loads((out / "train_info.json").read_text())["env_kwargs"] == {"episode_length": 0.2}
    rows = list(csv.DictReader((out / "progress.csv").open()))
    assert [int(r["timesteps"]) for r in rows] == [h["timesteps"] for h in ppo.history]
    assert info["wall_time_s"] == pytest.approx(ppo.history[-1]["time_s"])
    assert (out / "checkpoint.pt").read_bytes() == path.read_bytes()
    obs = np.random.default_rng(1).uniform(-1, 1, (4, 62))
    policy = load_push_policy(out / "push_recovery_policy.pt")
    np.testing.assert_allclose(policy.predict(obs), ppo.predict(obs), rtol=1e-5, atol=1e-6)
    assert policy.metadata["total_timesteps"] == 20
    # load_pretrained_push_policy reads data/push_recovery/
    monkeypatch.setenv("ADHERENT_LITE_DATA", str(tmp_path))
    np.testing.assert_allclose(load_pretrained_push_policy().predict(obs), ppo.predict(obs), rtol=1e-5, atol=1e-6)


def test_export_in_place_keeps_the_checkpoint(trained, tmp_path):
    _, path = trained
    (tmp_path / "checkpoint.pt").write_bytes(path.read_bytes())
    export_checkpoint(tmp_path / "checkpoint.pt", tmp_path)
    assert (tmp_path / "checkpoint.pt").read_bytes() == path.read_bytes()
    assert not (tmp_path / "checkpoint.pt.tmp").exists()


def test_export_rejects_bad_inputs(trained, tmp_path):
    _, path = trained
    with pytest.raises(FileNotFoundError, match="does not exist"):
        export_checkpoint(tmp_path / "nope.pt", tmp_path / "out")
    with pytest.raises(TypeError, match="env_kwargs"):
        export_checkpoint(path, tmp_path / "out", env_kwargs=[1])
    export_checkpoint(path, tmp_path / "a")
    with pytest.raises(ValueError, match="not a PPO checkpoint"):
        export_checkpoint(tmp_path / "a" / "push_recovery_policy.pt", tmp_path / "b")
    torch.save({"format": "something else"}, tmp_path / "bad.pt")
    with pytest.raises(ValueError, match="neither a push-policy file"):
        export_checkpoint(tmp_path / "bad.pt", tmp_path / "c")
