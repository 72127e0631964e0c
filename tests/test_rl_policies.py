"""Gaussian policy, value net, action mapping and running statistics vs torch.distributions / numpy."""

import math

import numpy as np
import pytest
import torch

from adherent_lite.rl import GaussianPolicy, RunningMeanStd, ValueNet, mlp, to_env_action


def test_log_prob_and_entropy_match_torch_distributions():
    pi = GaussianPolicy(5, 3, hidden=(16, 16), log_std_init=-0.5, seed=0)
    with torch.no_grad():
        pi.log_std.copy_(torch.tensor([-0.5, 0.2, 0.0]))
    obs = torch.randn(7, 5, generator=torch.Generator().manual_seed(1))
    act = torch.randn(7, 3, generator=torch.Generator().manual_seed(2))
    ref = torch.distributions.Normal(pi(obs), pi.log_std.exp()).log_prob(act).sum(-1)
    torch.testing.assert_close(pi.log_prob(obs, act), ref)
    torch.testing.assert_close(pi.distribution(obs).log_prob(act).sum(-1), ref)
    torch.testing.assert_close(pi.entropy(), torch.distributions.Normal(0.0, pi.log_std.exp()).entropy().sum())


def test_fixed_and_learned_std():
    learned = GaussianPolicy(2, 2, seed=0)
    fixed = GaussianPolicy(2, 2, learn_std=False, log_std_init=math.log(0.3), seed=0)
    assert any(p is learned.log_std for p in learned.parameters())
    assert all(p is not fixed.log_std for p in fixed.parameters())
    torch.testing.assert_close(fixed.log_std.exp(), torch.full((2,), 0.3))
    assert "log_std" in fixed.state_dict()  # saved with checkpoints either way
    for pi in (learned, fixed):
        pi.set_std(0.07)
        torch.testing.assert_close(pi.distribution(torch.zeros(1, 2)).stddev, torch.full((1, 2), 0.07))
    assert learned.log_std.requires_grad and not fixed.log_std.requires_grad
    for bad in (0.0, -0.1, float("inf")):
        with pytest.raises(ValueError, match="std"):
            learned.set_std(bad)


def test_initialization_is_seeded_and_orthogonal():
    a, b, c = (GaussianPolicy(4, 2, hidden=(32, 32), seed=s) for s in (0, 0, 1))
    for pa, pb in zip(a.parameters(), b.parameters()):
        torch.testing.assert_close(pa, pb)
    assert not torch.equal(a.mean_net[0].weight, c.mean_net[0].weight)
    W = a.mean_net[2].weight.detach()  # 32x32 hidden layer, gain sqrt(2)
    torch.testing.assert_close(W @ W.T, 2.0 * torch.eye(32), atol=1e-5, rtol=0)
    assert a.mean_net[-1].weight.abs().max() < 0.05  # small output layer: mean starts near 0
    v = ValueNet(4, hidden=(8,), activation="relu", seed=0)
    assert v(torch.zeros(3, 4)).shape == (3,)


def test_to_env_action_clip_and_squash():
    low, high = np.array([-2.0, 0.0]), np.array([2.0, 1.0])
    u = np.array([[-5.0, 0.5], [0.0, 3.0]])
    np.testing.assert_allclose(to_env_action(u, low, high, "clip"), [[-2.0, 0.5], [0.0, 1.0]])
    sq = to_env_action(u, low, high, "squash")
    np.testing.assert_allclose(sq, low + 0.5 * (np.tanh(u) + 1) * (high - low))
    assert np.all(sq >= low) and np.all(sq <= high)
    with pytest.raises(ValueError, match="bounded action space"):
        to_env_action(u, np.array([-np.inf, 0]), high, "squash")
    with pytest.raises(ValueError, match="action_mode must be one of"):
        to_env_action(u, low, high, "tanh")


def test_running_mean_std_matches_numpy_over_all_batches():
    rng = np.random.default_rng(0)
    batches = [rng.normal(loc=3.0, scale=2.0, size=(n, 3)) for n in (1, 5, 17, 40)]
    rms = RunningMeanStd(3)
    for b in batches:
        rms.update(b)
    allx = np.concatenate(batches)
    np.testing.assert_allclose(rms.mean, allx.mean(axis=0), atol=1e-12)
    np.testing.assert_allclose(rms.var, allx.var(axis=0), atol=1e-12)
    z = rms.normalize(allx)
    np.testing.assert_allclose(z.mean(axis=0), 0.0, atol=1e-9)
    other = RunningMeanStd(3)
    other.load_state_dict(rms.state_dict())
    np.testing.assert_array_equal(other.normalize(allx), z)
    assert np.abs(RunningMeanStd(1, clip=2.0).normalize(np.array([[100.0]]))).max() == 2.0


def test_merged_statistics_of_shards_are_the_one_pass_statistics():
    """Parallel workers: each shard's own statistics merged (any grouping, empty shards too) = one pass."""
    rng = np.random.default_rng(1)
    shards = [rng.normal(loc=-5.0, scale=0.1, size=(n, 2)) + 1e3 * k for k, n in enumerate((3, 0, 11, 1, 29))]
    parts = []
    for x in shards:
        part = RunningMeanStd(2)
        part.update(x[: len(x) // 2])
        part.update(x[len(x) // 2:])
        parts.append(part)
    allx = np.concatenate(shards)
    for order in ((0, 1, 2, 3, 4), (4, 2, 0, 3, 1)):
        rms = RunningMeanStd(2)
        for k in order:
            rms.merge(parts[k])
        assert rms.count == len(allx)
        np.testing.assert_allclose(rms.mean, allx.mean(axis=0), rtol=1e-13)
        np.testing.assert_allclose(rms.var, allx.var(axis=0), rtol=1e-11)
    with pytest.raises(ValueError, match="RunningMeanStd of dim 2; got dim 3"):
        rms.merge(RunningMeanStd(3))


def test_policy_module_rejects_bad_inputs():
    with pytest.raises(ValueError, match="activation must be one of"):
        mlp((3, 4, 1), activation="swish")
    with pytest.raises(ValueError, match="at least an input and an output"):
        mlp((3,))
    with pytest.raises(TypeError, match="hidden must be a sequence"):
        GaussianPolicy(3, 1, hidden=64)
    with pytest.raises(ValueError, match="obs_dim must be >= 1"):
        GaussianPolicy(0, 1)
    with pytest.raises(ValueError, match="x must have shape"):
        RunningMeanStd(3).update(np.zeros((2, 4)))
    with pytest.raises(ValueError, match="x must be finite"):
        RunningMeanStd(1).update(np.array([[np.nan]]))
