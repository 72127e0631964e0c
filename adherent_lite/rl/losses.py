"""Policy-gradient objectives, from REINFORCE to PPO (thesis §2.2.3, Eqs. 2.2.31-2.2.42).

Taught in ``book/05_policy_gradients_ppo.ipynb``.

Sign convention: as in the thesis, every ``*_objective`` is a quantity to **maximize** by gradient
ascent (Eq. 2.2.26); a trainer minimizes its negative. All functions take torch tensors (or
anything ``torch.as_tensor`` accepts) and return a scalar tensor that autograd differentiates.
``Ê_t`` (the empirical average over a batch of timesteps) is the mean over all entries.

* :func:`score_function_gradient` — the log-derivative trick (Eqs. 2.2.27-2.2.29) on its own: a
  sample estimate of ``∇ E_{x~N(mu, sigma^2)}[f(x)]`` that never differentiates f.
* :func:`reinforce_objective` — vanilla policy gradient / REINFORCE, Eq. (2.2.32b): for each sampled
  trajectory, its return ``G(tau)`` times the sum of its log-likelihoods, averaged over trajectories;
  its gradient is the estimate ĝ of Eq. (2.2.31).
* :func:`policy_gradient_objective` — ``L^PG = Ê_t[log pi_theta(a_t|s_t) Â_t]`` (Eq. 2.2.35), whose
  gradient is the advantage form of ĝ (Eq. 2.2.34).
* :func:`likelihood_ratio` — ``r_t(theta) = pi_theta / pi_theta_old`` from log-probabilities.
* :func:`surrogate_objective` — importance-sampled ``L^IS = Ê_t[r_t Â_t]`` (Eq. 2.2.36). At
  theta = theta_old its gradient equals that of L^PG, since ∇r = r ∇log pi and r = 1 there.
* :func:`clipped_surrogate_objective` — ``L^CLIP`` (Eq. 2.2.38), in the printed ``min`` form or the
  equivalent ``clamp`` form (``min(r, 1+eps) Â`` for Â >= 0, ``max(r, 1-eps) Â`` for Â < 0).
* :func:`gaussian_kl` — closed-form ``KL[pi_old || pi]`` between diagonal Gaussians, the divergence
  of Eqs. (2.2.37)-(2.2.40).
* :func:`kl_penalty_objective` — ``L^KLPEN`` (Eq. 2.2.39); :func:`update_kl_coef` — the adaptive beta
  rule of Eq. (2.2.41); :func:`clipped_kl_objective` — ``L^CLIP+KLPEN`` (Eq. 2.2.42), the variant
  used for push recovery (§4.2.2).
* :func:`value_loss` — the critic's squared error, :func:`approx_kl`, :func:`clip_fraction`,
  :func:`explained_variance` — the diagnostics PPO implementations log.

Peer equivalents: the policy loss in ``stable_baselines3.ppo.PPO.train`` (clamp form, no KL term) and
``ray.rllib.algorithms.ppo.ppo_torch_policy.PPOTorchPolicy.loss`` (min form plus ``kl_coeff * KL``;
RLlib's own beta update uses thresholds 2 d* / 0.5 d* and factors 1.5 / 0.5, not Eq. 2.2.41).

>>> import torch
>>> ratio = torch.tensor([0.5, 1.0, 1.5]); adv = torch.tensor([1.0, 1.0, 1.0])
>>> round(float(clipped_surrogate_objective(ratio, adv, clip=0.2)), 6)  # (0.5 + 1.0 + 1.2) / 3
0.9
>>> update_kl_coef(0.2, kl=0.1, kl_target=0.01)  # d > 1.5 d*: double beta
0.4
"""

from __future__ import annotations

import numpy as np
import torch

from adherent_lite.checks import as_count, as_real
from adherent_lite.rl.policies import gaussian_log_prob

CLIP_FORMS = ("min", "clamp")
"""Two algebraically equal ways of writing Eq. (2.2.38)."""


def _tensor(x, name: str) -> torch.Tensor:
    t = x if isinstance(x, torch.Tensor) else torch.as_tensor(np.asarray(x, dtype=np.float64))
    if not (t.is_floating_point()):
        t = t.to(torch.get_default_dtype())
    if t.numel() == 0:
        raise ValueError(f"{name} must not be empty")
    if not torch.isfinite(t).all():
        raise ValueError(f"{name} must be finite; got {int((~torch.isfinite(t)).sum())} NaN or inf entries")
    return t


def _same_shape(a: torch.Tensor, b: torch.Tensor, na: str, nb: str) -> None:
    if a.shape != b.shape:
        raise ValueError(f"{na} and {nb} must have the same shape; got {tuple(a.shape)} and {tuple(b.shape)}")


def _check_ratio(ratio) -> torch.Tensor:
    """A likelihood ratio: finite and >= 0. Zero is allowed: exp(log pi - log pi_old) underflows to 0
    (float32: below about e^-103) once an update has moved the mean many standard deviations away
    from a sample, which a small policy std makes common (measured: std 0.08 rad/s on the 23-D
    push-recovery actions)."""
    r = _tensor(ratio, "ratio")
    if (r < 0).any():
        raise ValueError("ratio must be >= 0 (a ratio of probability densities); build it with likelihood_ratio")
    return r


def _clip_param(clip) -> float:
    return as_real(clip, "clip", 0.0, 1.0, low_open=True, high_open=True)


def _beta(beta) -> float:
    return as_real(float(beta) if isinstance(beta, torch.Tensor) else beta, "beta", 0.0)


def score_function_gradient(f, mean, log_std, n_samples: int = 1000, seed: int | None = None,
                            baseline: bool = False) -> tuple[torch.Tensor, torch.Tensor]:
    """Estimate ``∇ E_{x ~ N(mean, diag exp(log_std)^2)}[f(x)]`` with respect to (mean, log_std).

    The log-derivative trick (thesis Eqs. 2.2.27-2.2.29) moves the gradient inside the expectation:
    ``∇ E[f(x)] = E[f(x) ∇ log p(x)]``, estimated by the sample mean over ``n_samples`` draws, with
    f evaluated only (it may be a black box, like an environment's return). With ``baseline=True``
    each sample's f is reduced by the leave-one-out mean of the others, which keeps the estimate
    unbiased (E[∇ log p] = 0) and lowers its variance. ``f`` maps an (n, d) tensor to (n,) values.
    Returns ``(grad_mean, grad_log_std)``, each of shape (d,).
    """
    mu = _tensor(mean, "mean").to(torch.float64).reshape(-1).detach().requires_grad_(True)
    ls = _tensor(log_std, "log_std").to(torch.float64).reshape(-1)
    if ls.shape != mu.shape:
        raise ValueError(f"log_std must have the shape of mean {tuple(mu.shape)}; got {tuple(ls.shape)}")
    ls = ls.detach().requires_grad_(True)
    n = as_count(n_samples, "n_samples", minimum=2)
    gen = torch.Generator().manual_seed(int(seed)) if seed is not None else None
    with torch.no_grad():
        x = mu + ls.exp() * torch.randn(n, mu.numel(), generator=gen, dtype=torch.float64)
        fx = torch.as_tensor(f(x), dtype=torch.float64)
    if fx.shape != (n,):
        raise ValueError(f"f must map an (n, d) batch to n values; got shape {tuple(fx.shape)}")
    w = fx - (fx.sum() - fx) / (n - 1) if baseline else fx
    surrogate = (w * gaussian_log_prob(x, mu, ls)).mean()
    g_mu, g_ls = torch.autograd.grad(surrogate, (mu, ls))
    return g_mu, g_ls


def reinforce_objective(log_probs, episode_returns, mask=None) -> torch.Tensor:
    """REINFORCE: ``(1/|D|) sum_tau G(tau) sum_t log pi_theta(a_t|s_t)`` (thesis Eq. 2.2.32b).

    ``log_probs``: (n_traj, T) log-likelihoods of the actions of each trajectory (zero-padded when
    lengths differ, with ``mask`` (n_traj, T) True on real steps); ``episode_returns``: (n_traj,)
    returns G(tau) (Eq. 2.2.13), treated as constants. Its gradient is ĝ of Eq. (2.2.32).
    """
    lp = _tensor(log_probs, "log_probs")
    if lp.ndim != 2:
        raise ValueError(f"log_probs must have shape (n_traj, T); got {tuple(lp.shape)}")
    G = _tensor(episode_returns, "episode_returns").to(lp.dtype)
    if G.shape != lp.shape[:1]:
        raise ValueError(f"episode_returns must have shape ({lp.shape[0]},) (one per trajectory); got {tuple(G.shape)}")
    if mask is not None:
        m = torch.as_tensor(mask, dtype=torch.bool)
        if m.shape != lp.shape:
            raise ValueError(f"mask must have the shape of log_probs {tuple(lp.shape)}; got {tuple(m.shape)}")
        lp = torch.where(m, lp, torch.zeros_like(lp))
    return (G.detach() * lp.sum(dim=1)).mean()


def policy_gradient_objective(log_prob, advantages) -> torch.Tensor:
    """``L^PG = Ê_t[log pi_theta(a_t|s_t) Â_t]`` (thesis Eq. 2.2.35); advantages are constants."""
    lp = _tensor(log_prob, "log_prob")
    adv = _tensor(advantages, "advantages").to(lp.dtype)
    _same_shape(lp, adv, "log_prob", "advantages")
    return (lp * adv.detach()).mean()


def likelihood_ratio(log_prob, log_prob_old) -> torch.Tensor:
    """``r_t(theta) = pi_theta(a_t|s_t) / pi_theta_old(a_t|s_t)`` = exp(log pi - log pi_old) (Eq. 2.2.36)."""
    lp = _tensor(log_prob, "log_prob")
    lp_old = _tensor(log_prob_old, "log_prob_old").to(lp.dtype)
    _same_shape(lp, lp_old, "log_prob", "log_prob_old")
    return torch.exp(lp - lp_old.detach())


def surrogate_objective(ratio, advantages) -> torch.Tensor:
    """Importance-sampled surrogate ``L^IS = Ê_t[r_t(theta) Â_t]`` (thesis Eq. 2.2.36)."""
    r = _check_ratio(ratio)
    adv = _tensor(advantages, "advantages").to(r.dtype)
    _same_shape(r, adv, "ratio", "advantages")
    return (r * adv.detach()).mean()


def clipped_surrogate_objective(ratio, advantages, clip: float = 0.2, form: str = "min") -> torch.Tensor:
    """``L^CLIP = Ê_t[min(r_t Â_t, clip(r_t, 1-eps, 1+eps) Â_t)]`` (thesis Eq. 2.2.38), ``eps = clip``.

    ``form="min"`` evaluates the printed expression; ``form="clamp"`` the equivalent one-sided clamp
    (``min(r, 1+eps) Â`` where Â >= 0, ``max(r, 1-eps) Â`` where Â < 0), which shows that the clip
    only ever removes the incentive to move r further in the direction that helps.
    """
    r = _check_ratio(ratio)
    adv = _tensor(advantages, "advantages").to(r.dtype).detach()
    _same_shape(r, adv, "ratio", "advantages")
    eps = _clip_param(clip)
    if form == "min":
        per_step = torch.minimum(r * adv, torch.clamp(r, 1.0 - eps, 1.0 + eps) * adv)
    elif form == "clamp":
        per_step = torch.where(adv >= 0, torch.clamp(r, max=1.0 + eps), torch.clamp(r, min=1.0 - eps)) * adv
    else:
        raise ValueError(f"form must be one of {CLIP_FORMS}; got {form!r}")
    return per_step.mean()


def gaussian_kl(mean_old, log_std_old, mean, log_std) -> torch.Tensor:
    """``KL[N(mean_old, s_old^2) || N(mean, s^2)]`` per sample for diagonal Gaussians, summed over the last axis.

    ``sum_i [log(s_i / s_old_i) + (s_old_i^2 + (mean_old_i - mean_i)^2) / (2 s_i^2) - 1/2]``, the order
    ``KL[pi_old, pi_theta]`` of Eqs. (2.2.37)-(2.2.40). Log-stds broadcast against the means.
    """
    mo, m = _tensor(mean_old, "mean_old"), _tensor(mean, "mean")
    lso, ls = _tensor(log_std_old, "log_std_old"), _tensor(log_std, "log_std")
    _same_shape(mo, m, "mean_old", "mean")
    try:
        kl = ls - lso + (torch.exp(2 * lso) + (mo - m) ** 2) / (2 * torch.exp(2 * ls)) - 0.5
    except RuntimeError as err:
        raise ValueError(f"log_std and log_std_old must broadcast against the means {tuple(m.shape)}: {err}") from None
    return kl.sum(-1)


def kl_penalty_objective(ratio, advantages, kl, beta: float) -> torch.Tensor:
    """``L^KLPEN = Ê_t[r_t Â_t - beta KL[pi_old, pi_theta]]`` (thesis Eq. 2.2.39); ``kl`` per sample."""
    r = _check_ratio(ratio)
    adv = _tensor(advantages, "advantages").to(r.dtype)
    k = _tensor(kl, "kl").to(r.dtype)
    _same_shape(r, adv, "ratio", "advantages")
    _same_shape(r, k, "ratio", "kl")
    return (r * adv.detach() - _beta(beta) * k).mean()


def clipped_kl_objective(ratio, advantages, kl, clip: float, beta: float) -> torch.Tensor:
    """``L^CLIP+KLPEN`` = L^CLIP - beta Ê_t[KL] (thesis Eq. 2.2.42), the push-recovery objective of §4.2.2."""
    k = _tensor(kl, "kl")
    r = _check_ratio(ratio)
    _same_shape(r, k, "ratio", "kl")
    return clipped_surrogate_objective(r, advantages, clip) - _beta(beta) * k.to(r.dtype).mean()


def update_kl_coef(beta: float, kl: float, kl_target: float) -> float:
    """The adaptive-KL rule of thesis Eq. (2.2.41): halve beta when d < d*/1.5, double it when d > 1.5 d*.

    ``kl`` is the measured mean divergence d (Eq. 2.2.40) after a policy update, ``kl_target`` is d*.

    >>> update_kl_coef(0.2, kl=0.001, kl_target=0.01), update_kl_coef(0.2, kl=0.01, kl_target=0.01)
    (0.1, 0.2)
    """
    beta = _beta(beta)
    d = as_real(float(kl) if isinstance(kl, torch.Tensor) else kl, "kl", 0.0)
    d_star = as_real(kl_target, "kl_target", 0.0, low_open=True)
    if d < d_star / 1.5:
        return beta / 2.0
    if d > d_star * 1.5:
        return beta * 2.0
    return beta


def value_loss(values, returns) -> torch.Tensor:
    """Critic loss ``Ê_t[(V_phi(s_t) - G^lambda_t)^2] / 2`` (the regression of Eq. 2.1.18 on GAE returns)."""
    v = _tensor(values, "values")
    ret = _tensor(returns, "returns").to(v.dtype)
    _same_shape(v, ret, "values", "returns")
    return 0.5 * ((v - ret.detach()) ** 2).mean()


def approx_kl(log_prob, log_prob_old) -> torch.Tensor:
    """Sample estimate of KL[pi_old || pi] from log-likelihood ratios: Ê[(r - 1) - log r] (>= 0, unbiased).

    The estimator SB3 logs as ``approx_kl``; for Gaussians :func:`gaussian_kl` gives the exact value.
    """
    log_r = _tensor(log_prob, "log_prob") - _tensor(log_prob_old, "log_prob_old")
    return ((torch.exp(log_r) - 1.0) - log_r).mean()


def clip_fraction(ratio, clip: float) -> torch.Tensor:
    """Fraction of samples whose ratio lies outside [1 - eps, 1 + eps]."""
    r = _check_ratio(ratio)
    return ((r - 1.0).abs() > _clip_param(clip)).to(r.dtype).mean()


def explained_variance(values, returns) -> float:
    """``1 - Var[G - V] / Var[G]``: 1 for a perfect critic, 0 for a constant one, NaN if Var[G] = 0."""
    v = np.asarray(values, dtype=np.float64).ravel()
    g = np.asarray(returns, dtype=np.float64).ravel()
    if v.shape != g.shape:
        raise ValueError(f"values and returns must have the same size; got {v.size} and {g.size}")
    var = g.var()
    return float("nan") if var == 0 else float(1.0 - (g - v).var() / var)
