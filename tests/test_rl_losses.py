"""Policy-gradient objectives (Eqs. 2.2.31-2.2.42): hand-computed values, autograd identities, KL closed form."""

import numpy as np
import pytest
import torch

from adherent_lite.rl import (
    GaussianPolicy,
    approx_kl,
    clip_fraction,
    clipped_kl_objective,
    clipped_surrogate_objective,
    explained_variance,
    gaussian_kl,
    kl_penalty_objective,
    likelihood_ratio,
    policy_gradient_objective,
    reinforce_objective,
    score_function_gradient,
    surrogate_objective,
    update_kl_coef,
    value_loss,
)

T64 = torch.float64


def test_hand_computed_values():
    ratio = torch.tensor([0.5, 0.9, 1.0, 1.25, 2.0], dtype=T64)
    adv = torch.tensor([1.0, -2.0, 3.0, -1.0, 0.5], dtype=T64)
    # L^IS: mean(r A) = (0.5 - 1.8 + 3 - 1.25 + 1) / 5
    assert float(surrogate_objective(ratio, adv)) == pytest.approx(1.45 / 5)
    # L^CLIP, eps = 0.2: min(rA, clip(r)A) per step = 0.5, -1.8, 3.0, -1.25, 0.6
    assert float(clipped_surrogate_objective(ratio, adv, clip=0.2)) == pytest.approx((0.5 - 1.8 + 3.0 - 1.25 + 0.6) / 5)
    kl = torch.tensor([0.0, 0.1, 0.2, 0.3, 0.4], dtype=T64)
    # L^KLPEN with beta 0.5: mean(rA) - 0.5 mean(KL) = 0.29 - 0.1
    assert float(kl_penalty_objective(ratio, adv, kl, beta=0.5)) == pytest.approx(0.29 - 0.1)
    assert float(clipped_kl_objective(ratio, adv, kl, clip=0.2, beta=0.5)) == pytest.approx(1.05 / 5 - 0.1)
    assert float(clip_fraction(ratio, 0.2)) == pytest.approx(3 / 5)  # 0.5, 1.25 and 2.0 lie outside [0.8, 1.2]
    # L^PG: mean(log pi * A)
    lp = torch.log(torch.tensor([0.5, 0.25], dtype=T64))
    assert float(policy_gradient_objective(lp, torch.tensor([2.0, -1.0], dtype=T64))) == pytest.approx(
        (2 * np.log(0.5) - np.log(0.25)) / 2)
    # REINFORCE, Eq. (2.2.32b): two trajectories with returns 3 and -1
    lps = torch.tensor([[-1.0, -2.0], [-0.5, 0.0]], dtype=T64)
    assert float(reinforce_objective(lps, torch.tensor([3.0, -1.0], dtype=T64))) == pytest.approx((3 * -3.0 + -1 * -0.5) / 2)
    assert float(reinforce_objective(lps, [3.0, -1.0], mask=[[True, False], [True, True]])) == pytest.approx(
        (3 * -1.0 + -1 * -0.5) / 2)
    assert float(value_loss(torch.tensor([1.0, 2.0]), torch.tensor([0.0, 4.0]))) == pytest.approx(0.5 * (1 + 4) / 2)
    torch.testing.assert_close(likelihood_ratio(torch.tensor([0.0]), torch.tensor([np.log(2.0)])), torch.tensor([0.5]))


def test_min_and_clamp_forms_are_equal():
    g = torch.Generator().manual_seed(0)
    ratio = torch.exp(0.5 * torch.randn(10_000, generator=g, dtype=T64))
    adv = torch.randn(10_000, generator=g, dtype=T64)
    adv[:10] = 0.0
    for eps in (0.1, 0.2, 0.3):
        a = clipped_surrogate_objective(ratio, adv, eps, form="min")
        b = clipped_surrogate_objective(ratio, adv, eps, form="clamp")
        assert float(abs(a - b)) < 1e-14


def _flat_grad(scalar, params):
    return torch.cat([g.reshape(-1) for g in torch.autograd.grad(scalar, params)])


def test_surrogate_gradients_at_theta_old_equal_the_policy_gradient():
    """At theta = theta_old: grad L^IS = grad L^CLIP = grad L^CLIP+KLPEN = grad L^PG = mean_t grad log pi A_t."""
    torch.manual_seed(0)
    pi = GaussianPolicy(4, 2, hidden=(16,), seed=3).double()
    params = list(pi.parameters())
    g = torch.Generator().manual_seed(1)
    obs = torch.randn(64, 4, generator=g, dtype=T64)
    with torch.no_grad():
        act = pi(obs) + pi.log_std.exp() * torch.randn(64, 2, generator=g, dtype=T64)
        lp_old = pi.log_prob(obs, act)
    adv = torch.randn(64, generator=g, dtype=T64)

    # policy-gradient estimate (Eq. 2.2.34) from per-sample score functions
    score_estimate = sum(_flat_grad(pi.log_prob(obs[i:i + 1], act[i:i + 1]).sum(), params) * adv[i] for i in range(64)) / 64
    grad_pg = _flat_grad(policy_gradient_objective(pi.log_prob(obs, act), adv), params)
    torch.testing.assert_close(grad_pg, score_estimate)

    def ratio():
        return likelihood_ratio(pi.log_prob(obs, act), lp_old)

    mean_old, log_std_old = pi(obs).detach(), pi.log_std.detach().clone()

    def kl():
        return gaussian_kl(mean_old, log_std_old, pi(obs), pi.log_std)

    for obj in (surrogate_objective(ratio(), adv), clipped_surrogate_objective(ratio(), adv, 0.2),
                kl_penalty_objective(ratio(), adv, kl(), beta=0.7),
                clipped_kl_objective(ratio(), adv, kl(), clip=0.3, beta=0.7)):
        torch.testing.assert_close(_flat_grad(obj, params), score_estimate)


def test_reinforce_gradient_is_eq_2_2_32b():
    pi = GaussianPolicy(3, 1, hidden=(8,), seed=0).double()
    params = list(pi.parameters())
    g = torch.Generator().manual_seed(5)
    obs = torch.randn(3, 6, 3, generator=g, dtype=T64)  # 3 trajectories of 6 steps
    act = torch.randn(3, 6, 1, generator=g, dtype=T64)
    G = torch.tensor([1.0, -2.0, 0.5], dtype=T64)
    lps = pi.log_prob(obs.reshape(-1, 3), act.reshape(-1, 1)).reshape(3, 6)
    grad = _flat_grad(reinforce_objective(lps, G), params)
    ref = sum(G[k] * sum(_flat_grad(pi.log_prob(obs[k, t:t + 1], act[k, t:t + 1]).sum(), params) for t in range(6))
              for k in range(3)) / 3
    torch.testing.assert_close(grad, ref)


def test_gaussian_kl_matches_torch_and_sample_estimate():
    g = torch.Generator().manual_seed(2)
    mo, m = torch.randn(50, 3, generator=g, dtype=T64), torch.randn(50, 3, generator=g, dtype=T64)
    lso, ls = 0.3 * torch.randn(3, generator=g, dtype=T64), 0.3 * torch.randn(3, generator=g, dtype=T64)
    D = torch.distributions
    ref = D.kl_divergence(D.Normal(mo, lso.exp()), D.Normal(m, ls.exp())).sum(-1)
    torch.testing.assert_close(gaussian_kl(mo, lso, m, ls), ref)
    assert float(gaussian_kl(mo, lso, mo, lso).abs().max()) < 1e-14
    # approx_kl (k3 estimator) is unbiased for KL[old || new] with samples from the old policy
    x = mo[0] + lso.exp() * torch.randn(400_000, 3, generator=g, dtype=T64)
    lp_old = D.Normal(mo[0], lso.exp()).log_prob(x).sum(-1)
    lp_new = D.Normal(mo[0] + 0.1, lso.exp() * 1.1).log_prob(x).sum(-1)
    exact = float(gaussian_kl(mo[0], lso, mo[0] + 0.1, lso + np.log(1.1)))
    assert float(approx_kl(lp_new, lp_old)) == pytest.approx(exact, rel=0.03)


def test_adaptive_beta_rule_eq_2_2_41():
    d_star = 0.01
    assert update_kl_coef(1.0, d_star / 1.5 - 1e-9, d_star) == 0.5
    assert update_kl_coef(1.0, d_star / 1.5, d_star) == 1.0  # boundaries keep beta
    assert update_kl_coef(1.0, d_star * 1.5, d_star) == 1.0
    assert update_kl_coef(1.0, d_star * 1.5 + 1e-9, d_star) == 2.0
    assert update_kl_coef(0.0, 1.0, d_star) == 0.0


def test_explained_variance():
    g = np.random.default_rng(0).normal(size=100)
    assert explained_variance(g, g) == 1.0
    assert explained_variance(np.full(100, g.mean()), g) == pytest.approx(0.0)
    assert np.isnan(explained_variance(np.zeros(3), np.ones(3)))


def test_losses_reject_bad_inputs():
    r, a = torch.ones(3), torch.ones(3)
    with pytest.raises(ValueError, match="ratio must be >= 0"):
        surrogate_objective(torch.tensor([1.0, -1.0, 1.0]), a)
    # An underflowed ratio (a sample the new policy finds e^-200 times less likely) is a valid 0.
    lp_new = torch.tensor([0.0, -200.0, 0.0], requires_grad=True)
    r0 = likelihood_ratio(lp_new, torch.zeros(3))
    assert r0[1] == 0.0
    obj = clipped_surrogate_objective(r0, a, 0.2)
    obj.backward()
    assert torch.isfinite(obj) and lp_new.grad[1] == 0.0
    with pytest.raises(ValueError, match="same shape"):
        clipped_surrogate_objective(r, torch.ones(4), 0.2)
    with pytest.raises(ValueError, match="clip must be > 0"):
        clipped_surrogate_objective(r, a, 0.0)
    with pytest.raises(ValueError, match="clip must be < 1"):
        clipped_surrogate_objective(r, a, 1.0)
    with pytest.raises(ValueError, match="form must be one of"):
        clipped_surrogate_objective(r, a, 0.2, form="max")
    with pytest.raises(ValueError, match="advantages must be finite"):
        policy_gradient_objective(torch.zeros(3), torch.tensor([0.0, float("nan"), 0.0]))
    with pytest.raises(ValueError, match="beta must be >= 0"):
        kl_penalty_objective(r, a, torch.zeros(3), beta=-1.0)
    with pytest.raises(ValueError, match="kl_target must be > 0"):
        update_kl_coef(1.0, 0.1, 0.0)
    with pytest.raises(ValueError, match="episode_returns must have shape"):
        reinforce_objective(torch.zeros(2, 3), torch.zeros(3))
    with pytest.raises(ValueError, match="log_probs must have shape"):
        reinforce_objective(torch.zeros(3), torch.zeros(3))
    with pytest.raises(ValueError, match="must not be empty"):
        surrogate_objective(torch.ones(0), torch.ones(0))


def test_score_function_gradient_matches_exact_gradient():
    """Log-derivative trick on J(mu, log sigma) = E[-|x - c|^2] = -(|mu - c|^2 + sum sigma^2)."""
    c = torch.tensor([2.0, -1.0], dtype=T64)
    mu, log_std = torch.tensor([0.5, 0.0], dtype=T64), torch.tensor([0.0, np.log(0.5)], dtype=T64)
    exact_mu, exact_ls = -2 * (mu - c), -2 * torch.exp(2 * log_std)

    def f(x):
        return -((x - c) ** 2).sum(-1)

    runs = {b: torch.stack([torch.cat(score_function_gradient(f, mu, log_std, 2000, seed=s, baseline=b))
                            for s in range(30)]) for b in (False, True)}
    exact = torch.cat([exact_mu, exact_ls])
    for est in runs.values():
        se = est.std(0) / np.sqrt(est.shape[0])
        assert bool((abs(est.mean(0) - exact) < 4.5 * se).all()), (est.mean(0), exact, se)
    assert bool((runs[True].std(0) < runs[False].std(0)).all())  # the baseline lowers the variance
    with pytest.raises(ValueError, match="f must map"):
        score_function_gradient(lambda x: x, mu, log_std, 10)
    with pytest.raises(ValueError, match="log_std must have the shape"):
        score_function_gradient(f, mu, torch.zeros(3), 10)
