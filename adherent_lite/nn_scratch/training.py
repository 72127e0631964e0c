"""The training loop, minibatches, and the 2D toy loss of the GD-versus-SGD picture (thesis §2.1.4).

Taught in ``book/04_backprop_from_scratch.ipynb``: :func:`train` minimizes the MSE + weight decay of
Eq. 2.1.19 with minibatches from :func:`minibatch_indices` (full batch: gradient descent,
Eq. 2.1.20; otherwise SGD, Eq. 2.1.21); :func:`minimize_path` records the iterates of an optimizer on
a 2D loss such as :func:`toy_loss_2d`, the analogue of the thesis' Fig. 2.4.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field

import numpy as np

from adherent_lite.checks import as_count, as_finite_array, as_real, as_rng
from adherent_lite.nn_scratch.losses import mse, mse_loss_and_grads
from adherent_lite.nn_scratch.mlp import MLP, as_batch, check_mlp, check_xy


def minibatch_indices(n_samples: int, batch_size: int | None, seed=0) -> Iterator[list[np.ndarray]]:
    """Endless stream of epochs; each epoch is a list of index arrays covering a fresh permutation.

    ``batch_size=None`` (or ≥ n_samples) yields the whole training set in order every epoch
    (gradient descent). The last minibatch of an epoch may be smaller. Share this stream to feed
    the same minibatches to another implementation (e.g. the torch twin in the notebook).
    """
    n_samples = as_count(n_samples, "n_samples")
    rng = as_rng(seed)
    if batch_size is None or as_count(batch_size, "batch_size") >= n_samples:
        while True:
            yield [np.arange(n_samples)]
    while True:
        perm = rng.permutation(n_samples)
        yield [perm[i : i + batch_size] for i in range(0, n_samples, batch_size)]


def _check_optimizer(optimizer):
    if not hasattr(optimizer, "step"):
        raise TypeError(
            f"optimizer must be an nn_scratch.SGD or Adam (anything with .step); got {type(optimizer).__name__}"
        )
    return optimizer


@dataclass
class TrainHistory:
    """Losses recorded by :func:`train`.

    ``step_loss[t]`` is the minibatch loss J (with weight decay) before update t; ``epoch_loss[e]``
    the full-training-set J after epoch e (index 0: before training); ``val_loss`` the validation
    MSE at the same instants (empty without validation data); ``wall_time`` seconds spent.
    """

    step_loss: list[float] = field(default_factory=list)
    epoch_loss: list[float] = field(default_factory=list)
    val_loss: list[float] = field(default_factory=list)
    wall_time: float = 0.0


def train(
    mlp: MLP,
    X,
    Y,
    *,
    optimizer,
    epochs: int,
    batch_size: int | None = None,
    weight_decay: float = 0.0,
    seed=0,
    X_val=None,
    Y_val=None,
    progress: bool = False,
) -> TrainHistory:
    """Minimize the MSE + weight decay (Eq. 2.1.19) of ``mlp`` on (X, Y), updating it in place.

    Each epoch visits the training set once in minibatches from :func:`minibatch_indices`
    (``batch_size=None``: full-batch gradient descent, Eq. 2.1.20; otherwise SGD, Eq. 2.1.21);
    every minibatch gradient is the average of the per-sample gradients (Eq. 2.1.22).
    ``optimizer`` is an :class:`SGD` or :class:`Adam`. ``progress=True`` shows a tqdm bar.
    """
    mlp = check_mlp(mlp)
    X, Y = check_xy(mlp, X, Y)
    optimizer = _check_optimizer(optimizer)
    epochs = as_count(epochs, "epochs")
    lam = as_real(weight_decay, "weight_decay", low=0)
    has_val = X_val is not None or Y_val is not None
    if has_val:
        X_val, Y_val = check_xy(mlp, X_val, Y_val)
    hist = TrainHistory()

    def record():
        hist.epoch_loss.append(mse_loss_and_grads(mlp, X, Y, lam)[0])
        if has_val:
            hist.val_loss.append(mse(mlp.forward(X_val), Y_val))

    record()
    batches = minibatch_indices(X.shape[0], batch_size, seed)
    epoch_iter = range(epochs)
    if progress:
        from tqdm.auto import tqdm

        epoch_iter = tqdm(epoch_iter, desc="train", unit="epoch")
    start = time.perf_counter()
    for _ in epoch_iter:
        for idx in next(batches):
            loss, grads = mse_loss_and_grads(mlp, X[idx], Y[idx], lam)
            hist.step_loss.append(loss)
            optimizer.step(mlp.params, grads)
        record()
    hist.wall_time = time.perf_counter() - start
    return hist


# --------------------------------------------------------------------------------------------
# 2D toy problem for the GD vs SGD picture (Fig. 2.4 analogue)
# --------------------------------------------------------------------------------------------

_TOY_WELLS = (  # (centre, depth, width²): a shallow local well and a deeper global one
    (np.array([-1.0, 0.8]), 0.5, 0.35),
    (np.array([1.2, -0.5]), 1.5, 0.8),
)
_TOY_BOWL = 0.1


def make_toy_samples_2d(n_samples: int = 256, spread: float = 2.0, seed=0) -> np.ndarray:
    """Per-sample tilts c^i ∈ R² (zero mean) for :func:`toy_loss_2d`, drawn from N(0, spread² I)."""
    n_samples = as_count(n_samples, "n_samples", minimum=2)
    spread = as_real(spread, "spread", low=0)
    C = as_rng(seed).normal(0.0, spread, size=(n_samples, 2))
    return C - C.mean(axis=0)


def toy_loss_2d(theta, samples=None):
    """A non-convex 2D loss J(θ) = (1/k) Σ_i ℓ(θ; c^i) and its gradient, for Fig. 2.4-style paths.

    ℓ(θ; c) = g(θ) + cᵀθ with g a bowl 0.1‖θ‖² carved by a shallow Gaussian well near (−1, 0.8)
    (local minimum) and a deeper one near (1.2, −0.5) (global minimum). The tilts c^i of
    :func:`make_toy_samples_2d` have zero mean, so the full-batch loss is exactly g, while a
    minibatch of k samples sees g tilted by the mean of its c^i: the SGD gradient noise of
    Eq. 2.1.21, whose variance shrinks like 1/k. ``theta`` may be (..., 2) (a grid); ``samples``
    None means the full-batch loss g. Returns ``(loss, grad)`` with shapes (...) and (..., 2).
    """
    theta = as_finite_array(theta, "theta")
    if theta.shape[-1:] != (2,):
        raise ValueError(f"theta must have shape (..., 2); got {theta.shape}")
    loss = _TOY_BOWL * np.sum(theta**2, axis=-1)
    grad = 2.0 * _TOY_BOWL * theta
    for centre, depth, width2 in _TOY_WELLS:
        d = theta - centre
        e = depth * np.exp(-np.sum(d**2, axis=-1) / width2)
        loss = loss - e
        grad = grad + (2.0 / width2) * e[..., None] * d
    if samples is not None:
        C = as_batch(samples, 2, "samples")
        c = C.mean(axis=0)
        loss = loss + theta @ c
        grad = grad + c
    return loss, grad


def minimize_path(
    loss_and_grad: Callable,
    theta0,
    samples,
    *,
    optimizer,
    n_steps: int,
    batch_size: int | None = None,
    seed=0,
) -> tuple[np.ndarray, np.ndarray]:
    """Run GD (``batch_size=None``) or SGD on a parameter vector and record its path.

    ``loss_and_grad(theta, samples_batch) -> (loss, grad)``, e.g. :func:`toy_loss_2d`; minibatches
    come from :func:`minibatch_indices` and the update from ``optimizer`` (:class:`SGD`, :class:`Adam`).
    Returns ``(path, losses)``: the n_steps + 1 iterates and the full-batch loss at each.
    """
    theta = np.array(as_finite_array(theta0, "theta0"), ndmin=1)
    if theta.ndim != 1:
        raise ValueError(f"theta0 must be a vector; got shape {theta.shape}")
    samples = as_finite_array(samples, "samples")
    if samples.ndim < 1 or samples.shape[0] < 1:
        raise ValueError(f"samples must be an array with one sample per row; got shape {samples.shape}")
    optimizer = _check_optimizer(optimizer)
    n_steps = as_count(n_steps, "n_steps", minimum=0)
    batches = minibatch_indices(samples.shape[0], batch_size, seed)
    path = [theta.copy()]
    losses = [float(loss_and_grad(theta, samples)[0])]
    epoch: list[np.ndarray] = []
    for _ in range(n_steps):
        if not epoch:
            epoch = list(next(batches))
        _, grad = loss_and_grad(theta, samples[epoch.pop(0)])
        optimizer.step([theta], [np.asarray(grad, dtype=float)])
        path.append(theta.copy())
        losses.append(float(loss_and_grad(theta, samples)[0]))
    return np.array(path), np.array(losses)
