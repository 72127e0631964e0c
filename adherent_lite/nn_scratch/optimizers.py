"""Optimizers: gradient descent, SGD with linear learning-rate decay, and Adam (thesis §2.1.4).

Taught in ``book/04_backprop_from_scratch.ipynb``: :class:`SGD` is Eqs. 2.1.20–2.1.22 (full-batch
gradients make it gradient descent, minibatch averages make it SGD), :func:`linear_lr_decay` is
Eq. 2.1.24, and :class:`Adam` (not in the thesis) is there for comparison. Each ``step`` updates a
list of (W, b) pairs, or of plain arrays, in place.

Peer: ``torch.optim.SGD`` / ``torch.optim.Adam`` with ``torch.optim.lr_scheduler.LinearLR``.
"""

from __future__ import annotations

import numpy as np

from adherent_lite.checks import as_count, as_real


def linear_lr_decay(k: int, lr0: float, lr_final: float, tau: int) -> float:
    """Learning rate of iteration k decaying linearly from ``lr0`` to ``lr_final`` in ``tau`` steps.

    η_k = (1 − α) η_0 + α η_τ with α = k/τ for k < τ, and η_k = η_τ afterwards (Eq. 2.1.24).
    Peer: ``torch.optim.lr_scheduler.LinearLR(start_factor=1, end_factor=lr_final/lr0, total_iters=tau)``.

    >>> linear_lr_decay(5, 1.0, 0.0, 10), linear_lr_decay(20, 1.0, 0.1, 10)
    (0.5, 0.1)
    """
    k = as_count(k, "k", minimum=0)
    lr0 = as_real(lr0, "lr0", low=0, low_open=True)
    lr_final = as_real(lr_final, "lr_final", low=0)
    tau = as_count(tau, "tau")
    if k >= tau:
        return lr_final
    alpha = k / tau
    return (1.0 - alpha) * lr0 + alpha * lr_final


def _leaves(params) -> list[np.ndarray]:
    """The arrays of ``[(W, b), ...]`` (or of a plain list of arrays), in order."""
    out = []
    for p in params:
        if isinstance(p, np.ndarray):
            out.append(p)
        else:
            out.extend(p)
    return out


class _LinearDecay:
    """Learning-rate bookkeeping shared by the optimizers: constant, or Eq. 2.1.24 when asked."""

    def _init_lr(self, lr, lr_final, decay_steps) -> None:
        self.lr = as_real(lr, "lr", low=0, low_open=True)
        if (lr_final is None) != (decay_steps is None):
            raise ValueError("lr_final and decay_steps must be given together (linear decay, Eq. 2.1.24)")
        self.lr_final = None if lr_final is None else as_real(lr_final, "lr_final", low=0)
        self.decay_steps = None if decay_steps is None else as_count(decay_steps, "decay_steps")
        self.t = 0  # number of updates done so far

    def current_lr(self) -> float:
        """η of the next update: ``lr``, or :func:`linear_lr_decay` at the current step."""
        if self.decay_steps is None:
            return self.lr
        return linear_lr_decay(self.t, self.lr, self.lr_final, self.decay_steps)


class SGD(_LinearDecay):
    """(Stochastic) gradient descent θ ← θ − η_k ∇J (Eqs. 2.1.20–2.1.21), updating arrays in place.

    Full-batch gradients make it gradient descent (Eq. 2.1.20); minibatch averages make it SGD
    (Eq. 2.1.21). With ``lr_final`` and ``decay_steps`` the rate follows :func:`linear_lr_decay`
    (Eq. 2.1.24); otherwise it stays ``lr``. Peer: ``torch.optim.SGD`` (+ ``LinearLR``).

    >>> theta = np.array([1.0])
    >>> SGD(lr=0.25).step([theta], [np.array([2.0])])
    >>> theta
    array([0.5])
    """

    def __init__(self, lr: float = 1e-2, lr_final: float | None = None, decay_steps: int | None = None):
        self._init_lr(lr, lr_final, decay_steps)

    def step(self, params, grads) -> None:
        """One update of every array in ``params`` (a list of (W, b) pairs or of arrays), in place."""
        lr = self.current_lr()
        for p, g in zip(_leaves(params), _leaves(grads), strict=True):
            p -= lr * g
        self.t += 1


class Adam(_LinearDecay):
    """Adam (Kingma & Ba 2015): per-parameter steps from bias-corrected moment estimates.

    m ← β₁ m + (1 − β₁) g, v ← β₂ v + (1 − β₂) g², θ ← θ − η m̂ / (√v̂ + ε) with
    m̂ = m / (1 − β₁ᵗ), v̂ = v / (1 − β₂ᵗ). ``lr_final``/``decay_steps`` decay η linearly as in
    Eq. 2.1.24. Weight decay, if wanted, goes in the loss (:func:`mse_loss_and_grads`).
    Peer: ``torch.optim.Adam`` (weight_decay=0, + ``LinearLR``).
    """

    def __init__(self, lr: float = 1e-3, beta1: float = 0.9, beta2: float = 0.999, eps: float = 1e-8,
                 lr_final: float | None = None, decay_steps: int | None = None):
        self._init_lr(lr, lr_final, decay_steps)
        for name, beta in (("beta1", beta1), ("beta2", beta2)):
            if not 0.0 <= as_real(beta, name, low=0) < 1.0:
                raise ValueError(f"{name} must be in [0, 1); got {beta}")
        self.beta1, self.beta2 = float(beta1), float(beta2)
        self.eps = as_real(eps, "eps", low=0, low_open=True)
        self._m: list[np.ndarray] | None = None
        self._v: list[np.ndarray] | None = None

    def step(self, params, grads) -> None:
        """One update of every array in ``params`` (a list of (W, b) pairs or of arrays), in place."""
        ps, gs = _leaves(params), _leaves(grads)
        if self._m is None:
            self._m = [np.zeros_like(p) for p in ps]
            self._v = [np.zeros_like(p) for p in ps]
        lr = self.current_lr()
        self.t += 1
        c1 = 1.0 - self.beta1**self.t
        c2 = 1.0 - self.beta2**self.t
        for p, g, m, v in zip(ps, gs, self._m, self._v, strict=True):
            m *= self.beta1
            m += (1.0 - self.beta1) * g
            v *= self.beta2
            v += (1.0 - self.beta2) * g * g
            p -= lr * (m / c1) / (np.sqrt(v / c2) + self.eps)
