"""Colored exploration noise: exact marginals, the spectrum it is named after, its use in PPO rollouts."""

import gymnasium
import numpy as np
import pytest
import torch

from adherent_lite.rl import PPO
from adherent_lite.rl.exploration import colored_noise


def _autocorrelation(x: np.ndarray, lag: int) -> float:
    return float((x[:, lag:] * x[:, :-lag]).mean() / (x * x).mean())


@pytest.mark.parametrize("length", [256, 255])
def test_beta_zero_is_white_and_every_beta_has_unit_variance(length):
    gen = torch.Generator().manual_seed(0)
    for beta in (0.0, 1.0, 2.0):
        x = colored_noise(beta, 4000, length, gen).double().numpy()
        # exact N(0, 1) marginals at the start, middle and end of the sequences (4000 samples: se ~0.022)
        assert np.allclose(x[:, [0, length // 2, -1]].var(axis=0), 1.0, atol=0.08)
        assert abs(x.mean()) < 0.05
    white = colored_noise(0.0, 4000, length, gen).double().numpy()
    cov = white.T @ white / white.shape[0]
    assert np.abs(cov - np.eye(length)).max() < 0.1  # independent samples


def test_the_spectrum_falls_as_f_to_the_minus_beta():
    gen = torch.Generator().manual_seed(1)
    f = np.fft.rfftfreq(1024)
    for beta in (0.5, 1.0, 2.0):
        x = colored_noise(beta, 2000, 1024, gen).double().numpy()
        power = (np.abs(np.fft.rfft(x, axis=1)) ** 2).mean(axis=0)
        slope = np.polyfit(np.log(f[2:-1]), np.log(power[2:-1]), 1)[0]
        assert slope == pytest.approx(-beta, abs=0.05)
    # pink noise is correlated in time, increasingly so for redder noise
    lag1 = [_autocorrelation(colored_noise(b, 2000, 512, gen).double().numpy(), 1) for b in (0.0, 1.0, 2.0)]
    assert abs(lag1[0]) < 0.02 and 0.6 < lag1[1] < 0.85 and lag1[2] > 0.95


def test_colored_noise_is_seeded_and_rejects_bad_arguments():
    a = colored_noise(1.0, 3, 64, torch.Generator().manual_seed(5))
    b = colored_noise(1.0, 3, 64, torch.Generator().manual_seed(5))
    assert torch.equal(a, b) and a.dtype == torch.float32
    for beta in (-0.1, 3.5, float("nan")):
        with pytest.raises(ValueError, match="beta"):
            colored_noise(beta, 3, 64)
    with pytest.raises(ValueError, match="length must be at least 2"):
        colored_noise(1.0, 3, 1)
    with pytest.raises(ValueError, match="n_series"):
        colored_noise(1.0, 0, 64)


def _pendulum_rollout_noise(**kw):
    ppo = PPO(lambda: gymnasium.make("Pendulum-v1"), n_envs=2, batch_size=256, minibatch_size=64, seed=0, **kw)
    try:
        buf = ppo.rollouts.collect(ppo.policy, ppo.value, ppo._noise, 300)
        std = ppo.policy.log_std.exp().detach().numpy()
        return (buf["u"] - buf["mean"]) / std, buf
    finally:
        ppo.close()


def test_ppo_rollouts_explore_with_colored_noise_and_keep_the_gaussian_log_probability():
    eps_white, _ = _pendulum_rollout_noise()
    eps_pink, buf = _pendulum_rollout_noise(noise_beta=1.0)
    # (steps, envs, 1): white noise is uncorrelated from step to step, pink noise is not
    assert abs(_autocorrelation(eps_white[:, :, 0].T, 1)) < 0.15
    assert _autocorrelation(eps_pink[:, :, 0].T, 1) > 0.4
    # the two envs get different sequences
    assert abs(np.corrcoef(eps_pink[:, 0, 0], eps_pink[:, 1, 0])[0, 1]) < 0.5
    # log pi_old is the Gaussian density of the sample, whatever the noise color
    expected = -0.5 * eps_pink[..., 0] ** 2 - 0.5 * np.log(2 * np.pi) - 0.0  # log_std_init = 0
    assert np.allclose(buf["logp"], expected, atol=1e-5)
    # same seed, same colored rollout
    again, _ = _pendulum_rollout_noise(noise_beta=1.0)
    assert np.array_equal(again, eps_pink)
    with pytest.raises(ValueError, match="noise_beta"):
        PPO(lambda: gymnasium.make("Pendulum-v1"), n_envs=1, batch_size=64, minibatch_size=32, noise_beta=-1.0)


def test_a_shard_draws_its_rows_of_the_colored_noise_of_all_envs():
    from adherent_lite.rl.config import check_config
    from adherent_lite.rl.policies import GaussianPolicy, ValueNet
    from adherent_lite.rl.rollout import Rollouts

    env_fn = lambda: gymnasium.make("Pendulum-v1")  # noqa: E731
    policy, value = GaussianPolicy(3, 1, seed=0), ValueNet(3, seed=1)

    def eps(n_envs, shard):
        r = Rollouts(env_fn, check_config(dict(n_envs=n_envs, noise_beta=1.0)), env_seed=7, shard=shard)
        try:
            buf = r.collect(policy, value, torch.Generator().manual_seed(3), 50)
        finally:
            r.close()
        return buf["u"] - buf["mean"]

    whole = eps(2, None)
    assert np.allclose(eps(1, (0, 2))[:, 0], whole[:, 0]) and np.allclose(eps(1, (1, 2))[:, 0], whole[:, 1])
