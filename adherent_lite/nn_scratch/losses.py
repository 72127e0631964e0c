"""Losses of a network and the finite-difference gradient check (thesis §2.1.2–2.1.3).

Taught in ``book/04_backprop_from_scratch.ipynb``: the MSE of Eq. 2.1.18 with the weight decay of
Eq. 2.1.19 (:func:`mse_loss_and_grads`), the Gaussian negative log-likelihood of Eqs. 2.1.15–2.1.17
with its erratum (:func:`gaussian_nll`, :func:`gaussian_nll_and_grads`), and :func:`gradient_check`,
central finite differences against the analytic gradient of backpropagation.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from adherent_lite.checks import as_count, as_finite_array, as_real, as_rng
from adherent_lite.nn_scratch.mlp import MLP, check_mlp, check_targets, check_xy


def mse(Y_hat, Y) -> float:
    """Mean over samples of the squared error norm, (1/N) Σ_i ‖ŷ^i − y^i‖² (Eq. 2.1.18).

    Note: the mean is over samples only (not over output components), unlike the default
    ``torch.nn.functional.mse_loss``, which also divides by m.

    >>> mse([[1.0, 1.0]], [[0.0, 0.0]])
    2.0
    """
    Y_hat = as_finite_array(Y_hat, "Y_hat")
    Y = as_finite_array(Y, "Y")
    if Y_hat.ndim != 2 or Y_hat.shape != Y.shape:
        raise ValueError(f"Y_hat and Y must be (N, m) arrays of the same shape; got {Y_hat.shape} and {Y.shape}")
    return float(np.sum((Y_hat - Y) ** 2) / Y.shape[0])


def mse_loss_and_grads(mlp: MLP, X, Y, weight_decay: float = 0.0):
    """J(θ) = (1/N) Σ_i ‖ŷ(x^i) − y^i‖² + λ Σ_l ‖W_l‖²_F and its gradient (Eqs. 2.1.18–2.1.19).

    ``weight_decay`` is λ. Following Eq. 2.1.19b only the weights w are decayed, not the biases.
    Returns ``(loss, grads)`` with ``grads`` shaped like ``mlp.params``: a list of (∂J/∂W, ∂J/∂b).
    Peer: ``((net(X) - Y) ** 2).sum(1).mean() + lam * sum((W ** 2).sum() for W in weights)``
    with ``torch.autograd``.
    """
    mlp = check_mlp(mlp)
    lam = as_real(weight_decay, "weight_decay", low=0)
    cache = mlp.forward_cache(X)
    N = cache.a[0].shape[0]
    residual = cache.a[-1] - check_targets(mlp, Y, N)
    loss = float(np.sum(residual * residual)) / N
    grads = mlp.backward(cache, (2.0 / N) * residual)  # ∂J/∂Ŷ: Eqs. 2.1.30c/2.1.31c averaged
    if lam:
        loss += lam * sum(float(np.sum(W * W)) for W, _ in mlp.params)
        grads = [(gW + 2.0 * lam * W, gb) for (gW, gb), (W, _) in zip(grads, mlp.params)]
    return loss, grads


def gaussian_nll(Y_hat, Y, sigma: float = 1.0) -> float:
    """Negative log-likelihood of Y under N(ŷ, σ² I_m), summed over the N samples (Eqs. 2.1.15–2.1.16).

    J = N m log σ + (N m / 2) log 2π + (1 / 2σ²) Σ_i ‖ŷ^i − y^i‖²
      = const + (N / 2σ²) · J_MSE,

    so minimizing it is minimizing the MSE of Eq. 2.1.18. Erratum Eq. (2.1.17): the thesis prints
    −N log σ − (N/2) log 2π − (1/2σ²) Σ‖ŷ − y‖², which is the log-likelihood (the sign is flipped:
    minimizing it would *maximize* the error) and drops the factor m of an m-dimensional Gaussian.
    Peer: ``-scipy.stats.multivariate_normal(mean, sigma**2 * I).logpdf(y).sum()``.

    >>> round(gaussian_nll([[0.0]], [[0.0]]), 6)  # (1/2) log 2π
    0.918939
    """
    sigma = as_real(sigma, "sigma", low=0, low_open=True)
    sse = mse(Y_hat, Y) * np.shape(Y)[0]
    N, m = np.shape(Y)
    return float(N * m * math.log(sigma) + 0.5 * N * m * math.log(2.0 * math.pi) + sse / (2.0 * sigma**2))


def gaussian_nll_and_grads(mlp: MLP, X, Y, sigma: float = 1.0):
    """:func:`gaussian_nll` of the network prediction and its gradient w.r.t. ``mlp.params``.

    The gradient equals N/(2σ²) times the MSE gradient of :func:`mse_loss_and_grads`.
    """
    mlp = check_mlp(mlp)
    sigma = as_real(sigma, "sigma", low=0, low_open=True)
    cache = mlp.forward_cache(X)
    Y = check_targets(mlp, Y, cache.a[0].shape[0])
    residual = cache.a[-1] - Y
    loss = gaussian_nll(cache.a[-1], Y, sigma)
    return loss, mlp.backward(cache, residual / sigma**2)


# --------------------------------------------------------------------------------------------
# gradient check
# --------------------------------------------------------------------------------------------


@dataclass
class GradientCheck:
    """Result of :func:`gradient_check`.

    ``max_rel_error`` = max over checked entries of |g − g_fd| / max(|g|, |g_fd|, floor);
    ``norm_rel_error`` = ‖g − g_fd‖ / max(‖g‖, ‖g_fd‖) over the checked entries.
    """

    max_rel_error: float
    norm_rel_error: float
    max_abs_error: float
    n_checked: int
    floor: float
    analytic: np.ndarray = field(repr=False)
    numeric: np.ndarray = field(repr=False)


def gradient_check(
    mlp: MLP,
    X,
    Y,
    *,
    loss_fn: Callable = mse_loss_and_grads,
    eps: float = 1e-5,
    max_entries: int | None = None,
    floor: float | None = None,
    seed=0,
    **loss_kwargs,
) -> GradientCheck:
    """Compare the analytic gradient of ``loss_fn`` with central finite differences.

    Each checked parameter θ_j is perturbed in place (and restored):
    g_fd = (J(θ_j + ε) − J(θ_j − ε)) / 2ε, with truncation error O(ε²) and rounding error
    O(ε_machine |J| / ε); the default ε = 1e-5 sits near the optimum ε_machine^(1/3).
    ``loss_fn(mlp, X, Y, **loss_kwargs)`` must return ``(loss, grads)``, e.g.
    :func:`mse_loss_and_grads` (``weight_decay=...``) or :func:`gaussian_nll_and_grads`
    (``sigma=...``). ``max_entries`` checks a random subset (drawn with ``seed``) for large
    networks. Entries much smaller than the largest gradient carry only rounding noise in g_fd, so
    the relative error uses the denominator max(|g|, |g_fd|, floor) with ``floor`` defaulting to
    1e-4 · max|g|. Needs a float64 network (in float32 the differences drown in rounding).
    """
    mlp = check_mlp(mlp)
    if mlp.dtype is not np.float64:
        raise TypeError("gradient_check needs a float64 MLP (finite differences are meaningless in float32)")
    eps = as_real(eps, "eps", low=0, low_open=True)
    X, Y = check_xy(mlp, X, Y)
    _, grads = loss_fn(mlp, X, Y, **loss_kwargs)
    arrays = [p for pair in mlp.params for p in pair]
    flat_grads = [g for pair in grads for g in pair]
    entries = [(k, j) for k, p in enumerate(arrays) for j in range(p.size)]
    if max_entries is not None and as_count(max_entries, "max_entries") < len(entries):
        pick = as_rng(seed).choice(len(entries), size=max_entries, replace=False)
        entries = [entries[i] for i in np.sort(pick)]
    analytic = np.empty(len(entries))
    numeric = np.empty(len(entries))
    for i, (k, j) in enumerate(entries):
        flat = arrays[k].reshape(-1)  # a view: perturbs the MLP's own array
        saved = flat[j]
        flat[j] = saved + eps
        j_plus = loss_fn(mlp, X, Y, **loss_kwargs)[0]
        flat[j] = saved - eps
        j_minus = loss_fn(mlp, X, Y, **loss_kwargs)[0]
        flat[j] = saved
        numeric[i] = (j_plus - j_minus) / (2.0 * eps)
        analytic[i] = flat_grads[k].reshape(-1)[j]
    if floor is None:
        floor = max(1e-4 * float(np.abs(analytic).max()), np.finfo(float).tiny)
    floor = as_real(floor, "floor", low=0, low_open=True)
    abs_err = np.abs(analytic - numeric)
    rel_err = abs_err / np.maximum(np.maximum(np.abs(analytic), np.abs(numeric)), floor)
    norm_scale = max(float(np.linalg.norm(analytic)), float(np.linalg.norm(numeric)), np.finfo(float).tiny)
    return GradientCheck(
        max_rel_error=float(rel_err.max()),
        norm_rel_error=float(np.linalg.norm(analytic - numeric)) / norm_scale,
        max_abs_error=float(abs_err.max()),
        n_checked=len(entries),
        floor=floor,
        analytic=analytic,
        numeric=numeric,
    )


