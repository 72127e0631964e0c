"""Feedforward networks and backpropagation from scratch, in numpy only (thesis §2.1).

What is here, with the thesis equations it implements:

* activations and their derivatives: :func:`sigmoid`, :func:`tanh`, :func:`relu`, :func:`elu`,
  :func:`linear` (Eqs. 2.1.2–2.1.6), plus :func:`softmax` and its backward pass for later chapters;
* :class:`MLP`, a dense multi-layer perceptron whose layer ``l`` holds ``W_l`` of shape
  (out, in) and ``b_l`` of shape (out,) exactly as in Eqs. 2.1.8–2.1.10, so that one sample is
  mapped by ``y = W_3 h(W_2 h(W_1 x + b_1) + b_2) + b_3`` (Eq. 2.1.11): hidden layers use the
  activation ``h``, the output layer is linear (Eq. 2.1.5);
* the backward pass (Eqs. 2.1.30–2.1.35) vectorized over a minibatch (:meth:`MLP.backward`);
* losses: the MSE of Eq. 2.1.18 with the weight decay of Eq. 2.1.19
  (:func:`mse_loss_and_grads`) and the Gaussian negative log-likelihood of Eqs. 2.1.15–2.1.17
  (:func:`gaussian_nll`, :func:`gaussian_nll_and_grads`);
* the normalized (Glorot) initialization of Eq. 2.1.23 with its erratum (:func:`glorot_bound`);
* gradient descent and minibatch SGD (Eqs. 2.1.20–2.1.22) with the linear learning-rate decay of
  Eq. 2.1.24 (:class:`SGD`, :func:`linear_lr_decay`), Adam for comparison (:class:`Adam`),
  a training loop (:func:`train`) and a path recorder for 2D toy losses (:func:`minimize_path`,
  :func:`toy_loss_2d`, the Fig. 2.4 analogue);
* :func:`gradient_check`, central finite differences against the analytic gradient.

Row convention: a batch ``X`` has one sample per row, shape (N, n_in); a layer therefore computes
``Z = A W^T + b`` (the transpose of Eq. 2.1.11 applied to every row).

Peer equivalent: ``torch.nn.Sequential(Linear, Tanh, ..., Linear)`` — ``torch.nn.Linear.weight``
has the same (out, in) layout, so weights copy over unchanged — with ``torch.autograd`` for the
gradients and ``torch.optim.SGD`` / ``torch.optim.Adam`` / ``torch.optim.lr_scheduler.LinearLR``.

>>> import numpy as np
>>> mlp = MLP([3, 16, 8, 2], activation="tanh", seed=0)
>>> [W.shape for W, b in mlp.params]
[(16, 3), (8, 16), (2, 8)]
>>> X = np.random.default_rng(1).normal(size=(5, 3))
>>> mlp.forward(X).shape
(5, 2)
>>> loss, grads = mse_loss_and_grads(mlp, X, np.zeros((5, 2)))
>>> gradient_check(mlp, X, np.zeros((5, 2))).max_rel_error < 1e-6
True
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from collections.abc import Callable, Iterator, Sequence

import numpy as np

from adherent_lite.checks import as_count, as_finite_array, as_real, as_rng

ACTIVATIONS = ("sigmoid", "tanh", "relu", "elu", "linear")
"""Names accepted wherever an activation is chosen (Eqs. 2.1.2–2.1.6)."""

INITS = ("glorot", "glorot_as_printed")
"""Weight initializations of :class:`MLP`: ``"glorot"`` is the correct normalized initialization;
``"glorot_as_printed"`` uses the bound as printed in Eq. 2.1.23 and exists only to show the erratum."""

_DTYPES = (np.float32, np.float64)


# --------------------------------------------------------------------------------------------
# validation helpers
# --------------------------------------------------------------------------------------------


def _as_batch(x, n_cols: int, name: str, dtype=np.float64) -> np.ndarray:
    """A finite (N, n_cols) float array with N >= 1."""
    arr = as_finite_array(x, name, dtype)
    if arr.ndim != 2 or arr.shape[1] != n_cols or arr.shape[0] < 1:
        hint = f"; use {name}[None, :] for a single sample" if arr.shape == (n_cols,) else ""
        raise ValueError(f"{name} must have shape (N, {n_cols}) with N >= 1; got {arr.shape}{hint}")
    return arr


def _check_activation(name) -> str:
    if name not in ACTIVATIONS:
        raise ValueError(f"unknown activation {name!r}; expected one of {', '.join(ACTIVATIONS)}")
    return name


# --------------------------------------------------------------------------------------------
# activations (Eqs. 2.1.2–2.1.6) and softmax
# --------------------------------------------------------------------------------------------


def _sigmoid(z: np.ndarray) -> np.ndarray:
    # exp of -|z| only: no overflow, and full relative accuracy on both tails.
    e = np.exp(-np.abs(z))
    return np.where(z >= 0, 1.0 / (1.0 + e), e / (1.0 + e))


def _elu(z: np.ndarray, alpha: float) -> np.ndarray:
    return np.where(z > 0, z, alpha * np.expm1(np.minimum(z, 0)))


def _forward_act(name: str, z: np.ndarray, alpha: float) -> np.ndarray:
    if name == "tanh":
        return np.tanh(z)
    if name == "sigmoid":
        return _sigmoid(z)
    if name == "relu":
        return np.maximum(z, 0)
    if name == "elu":
        return _elu(z, alpha)
    return z


def _derivative_act(name: str, z: np.ndarray, a: np.ndarray, alpha: float) -> np.ndarray:
    """h'(z), reusing the already computed activation a = h(z) where that is cheaper."""
    if name == "tanh":
        return 1.0 - a * a
    if name == "sigmoid":
        return a * (1.0 - a)
    if name == "relu":
        return (z > 0).astype(z.dtype)
    if name == "elu":
        # z <= 0: d/dz alpha (e^z - 1) = alpha e^z (the branch "otherwise" of Eq. 2.1.6); written with
        # exp rather than as a + alpha, which cancels catastrophically for very negative z.
        return np.where(z > 0, 1.0, alpha * np.exp(np.minimum(z, 0))).astype(z.dtype)
    return np.ones_like(z)


def activation(name: str, z, alpha: float = 1.0) -> np.ndarray:
    """Apply the activation ``name`` (one of :data:`ACTIVATIONS`) component-wise.

    ``alpha`` is the ELU hyperparameter of Eq. 2.1.6 (ignored by the others).

    >>> activation("relu", [-1.0, 2.0])
    array([0., 2.])
    """
    name = _check_activation(name)
    alpha = as_real(alpha, "alpha", low=0, low_open=True)
    z = as_finite_array(z, "z")
    return _forward_act(name, z, alpha)


def activation_derivative(name: str, z, alpha: float = 1.0) -> np.ndarray:
    """h'(z) of the activation ``name``, component-wise.

    At the kink z = 0 ReLU returns 0 and ELU returns ``alpha`` (the "otherwise" branch of
    Eqs. 2.1.4 and 2.1.6), the same one-sided choice as torch autograd.

    >>> activation_derivative("tanh", [0.0])
    array([1.])
    """
    name = _check_activation(name)
    alpha = as_real(alpha, "alpha", low=0, low_open=True)
    z = as_finite_array(z, "z")
    return _derivative_act(name, z, _forward_act(name, z, alpha), alpha)


def sigmoid(z) -> np.ndarray:
    """Logistic sigmoid σ(z) = 1 / (1 + e^(−z)) (Eq. 2.1.2), evaluated without overflow.

    >>> float(sigmoid(0.0))
    0.5
    """
    return activation("sigmoid", z)


def tanh(z) -> np.ndarray:
    """Hyperbolic tangent (e^(2z) − 1) / (e^(2z) + 1) (Eq. 2.1.3)."""
    return activation("tanh", z)


def relu(z) -> np.ndarray:
    """Rectified linear unit max(z, 0) (Eq. 2.1.4)."""
    return activation("relu", z)


def elu(z, alpha: float = 1.0) -> np.ndarray:
    """Exponential linear unit: z for z > 0, α (e^z − 1) otherwise (Eq. 2.1.6).

    >>> elu([-1.0, 1.0], alpha=2.0).round(4)
    array([-1.2642,  1.    ])
    """
    return activation("elu", z, alpha)


def linear(z) -> np.ndarray:
    """Linear unit h(z) = z (Eq. 2.1.5), the output activation of every :class:`MLP`."""
    return activation("linear", z)


def softmax(z, axis: int = -1) -> np.ndarray:
    """Softmax along ``axis``, exp(z_i) / Σ_j exp(z_j), shifted by the max for stability.

    Used by the MANN gating network in later chapters. Peer: ``torch.softmax``.

    >>> softmax([0.0, np.log(3.0)]).round(6)
    array([0.25, 0.75])
    """
    z = as_finite_array(z, "z")
    if z.ndim == 0:
        raise ValueError("softmax needs at least a 1-D array z; got a scalar")
    e = np.exp(z - np.max(z, axis=axis, keepdims=True))
    return e / np.sum(e, axis=axis, keepdims=True)


def softmax_backward(s, grad_s, axis: int = -1) -> np.ndarray:
    """Vector-Jacobian product of softmax: given s = softmax(z) and ∂J/∂s, return ∂J/∂z.

    ∂J/∂z_i = s_i (∂J/∂s_i − Σ_j s_j ∂J/∂s_j), the Jacobian diag(s) − s sᵀ applied to ∂J/∂s.
    """
    s = as_finite_array(s, "s")
    grad_s = as_finite_array(grad_s, "grad_s")
    if s.shape != grad_s.shape:
        raise ValueError(f"grad_s must have the shape of s {s.shape}; got {grad_s.shape}")
    return s * (grad_s - np.sum(s * grad_s, axis=axis, keepdims=True))


# --------------------------------------------------------------------------------------------
# initialization (Eq. 2.1.23 and its erratum)
# --------------------------------------------------------------------------------------------


def glorot_bound(fan_in: int, fan_out: int, as_printed: bool = False) -> float:
    """Half-width of the uniform normalized initialization of a layer with ``fan_in`` inputs.

    Correct (Glorot & Bengio 2010, their Eq. 16): √6 / √(fan_in + fan_out), so that
    Var(w) = bound²/3 = 2 / (fan_in + fan_out).

    Erratum Eq. (2.1.23): the thesis prints 6 / √(m + n), which is √6 times too wide (six times
    the variance) and saturates tanh/sigmoid units after a few layers; ``as_printed=True`` returns
    that value for the erratum demonstration only. Note also that m and n are the fan-out and fan-in
    of each *layer*, not the input and output sizes of the whole network.
    Peer: ``torch.nn.init.xavier_uniform_`` (gain 1).

    >>> round(glorot_bound(3, 3), 6), round(glorot_bound(3, 3, as_printed=True), 6)
    (1.0, 2.44949)
    """
    fan_in = as_count(fan_in, "fan_in")
    fan_out = as_count(fan_out, "fan_out")
    numerator = 6.0 if as_printed else math.sqrt(6.0)
    return numerator / math.sqrt(fan_in + fan_out)


def glorot_uniform(fan_in: int, fan_out: int, seed=0, as_printed: bool = False, dtype=np.float64) -> np.ndarray:
    """A (fan_out, fan_in) weight matrix drawn from U(−bound, bound), bound = :func:`glorot_bound`."""
    rng = as_rng(seed)
    bound = glorot_bound(fan_in, fan_out, as_printed=as_printed)
    return rng.uniform(-bound, bound, size=(fan_out, fan_in)).astype(dtype)


# --------------------------------------------------------------------------------------------
# the multi-layer perceptron
# --------------------------------------------------------------------------------------------


@dataclass
class ForwardCache:
    """What the forward pass keeps for backpropagation (§2.1.3).

    ``z[l]`` is the pre-activation of layer l+1, shape (N, n_{l+1}); ``a[0]`` is the input X and
    ``a[l]`` the activation of layer l (``a[-1]`` is the network output, equal to ``z[-1]``).
    """

    z: list[np.ndarray]
    a: list[np.ndarray]


class MLP:
    """Dense feedforward network with hidden activation ``activation`` and a linear output layer.

    ``sizes = [n_in, n_1, ..., n_out]``; ``params[l] = (W, b)`` with ``W`` of shape
    (sizes[l+1], sizes[l]) as in Eqs. 2.1.8–2.1.10 and ``b`` of shape (sizes[l+1],). Weights are
    drawn with the normalized initialization (:func:`glorot_bound`, the corrected Eq. 2.1.23) from
    ``numpy.random.default_rng(seed)``, biases start at zero; the same seed gives the same weights.
    ``alpha`` is the ELU hyperparameter (Eq. 2.1.6). ``dtype`` is float64 (default) or float32.

    >>> mlp = MLP([2, 4, 1], activation="relu", seed=0)
    >>> mlp.n_params
    17
    >>> MLP([2, 4, 1], activation="swish")
    Traceback (most recent call last):
    ...
    ValueError: unknown activation 'swish'; expected one of sigmoid, tanh, relu, elu, linear
    """

    def __init__(
        self,
        sizes: Sequence[int],
        activation: str = "tanh",
        seed=0,
        *,
        alpha: float = 1.0,
        init: str = "glorot",
        dtype=np.float64,
    ):
        try:
            widths = list(sizes) if not isinstance(sizes, (str, bytes)) else []
        except TypeError:
            widths = []
        if len(widths) < 2:
            raise ValueError(f"sizes must be a list [n_in, ..., n_out] of at least 2 layer widths; got {sizes!r}")
        self.sizes = tuple(as_count(n, f"sizes[{i}]") for i, n in enumerate(widths))
        self.activation = _check_activation(activation)
        self.alpha = as_real(alpha, "alpha", low=0, low_open=True)
        if init not in INITS:
            raise ValueError(f"unknown init {init!r}; expected one of {', '.join(INITS)}")
        self.dtype = _check_dtype(dtype)
        rng = as_rng(seed)
        self.params: list[tuple[np.ndarray, np.ndarray]] = [
            (
                glorot_uniform(n_in, n_out, rng, as_printed=(init == "glorot_as_printed"), dtype=self.dtype),
                np.zeros(n_out, dtype=self.dtype),
            )
            for n_in, n_out in zip(self.sizes[:-1], self.sizes[1:])
        ]

    @classmethod
    def from_params(cls, params, activation: str = "tanh", *, alpha: float = 1.0) -> "MLP":
        """Build an MLP around copies of given ``[(W, b), ...]``, checking that the shapes chain.

        float32 weights give a float32 network; anything else is converted to float64.
        """
        if isinstance(params, (str, bytes)) or not isinstance(params, Sequence) or len(params) < 1:
            raise ValueError("params must be a non-empty list of (W, b) pairs")
        first = np.asarray(params[0][0]) if isinstance(params[0], Sequence) and len(params[0]) == 2 else None
        dtype = np.float32 if first is not None and first.dtype == np.float32 else np.float64
        pairs = []
        for l, pair in enumerate(params):
            if isinstance(pair, (str, bytes)) or not isinstance(pair, Sequence) or len(pair) != 2:
                raise ValueError(f"params[{l}] must be a (W, b) pair")
            W = np.array(as_finite_array(pair[0], f"params[{l}][0] (W)", dtype))
            if W.ndim != 2 or W.size == 0:
                raise ValueError(f"params[{l}][0] (W) must be a non-empty 2-D (out, in) matrix; got shape {W.shape}")
            if l and W.shape[1] != pairs[-1][0].shape[0]:
                raise ValueError(
                    f"params[{l}][0] (W) must have {pairs[-1][0].shape[0]} columns to follow layer {l - 1}; "
                    f"got shape {W.shape}"
                )
            b = np.array(as_finite_array(pair[1], f"params[{l}][1] (b)", dtype))
            if b.shape != (W.shape[0],):
                raise ValueError(f"params[{l}][1] (b) must have shape ({W.shape[0]},); got {b.shape}")
            pairs.append((W, b))
        mlp = cls.__new__(cls)
        mlp.sizes = (pairs[0][0].shape[1],) + tuple(W.shape[0] for W, _ in pairs)
        mlp.activation = _check_activation(activation)
        mlp.alpha = as_real(alpha, "alpha", low=0, low_open=True)
        mlp.dtype = dtype
        mlp.params = pairs
        return mlp

    # -- properties ---------------------------------------------------------------------------
    @property
    def n_in(self) -> int:
        return self.sizes[0]

    @property
    def n_out(self) -> int:
        return self.sizes[-1]

    @property
    def depth(self) -> int:
        """Number of layers with weights (hidden layers + output layer), as counted in §2.1.1."""
        return len(self.params)

    @property
    def n_params(self) -> int:
        return sum(W.size + b.size for W, b in self.params)

    def copy(self) -> "MLP":
        """A deep copy (independent parameter arrays)."""
        return MLP.from_params(self.params, self.activation, alpha=self.alpha)

    def __repr__(self) -> str:
        return f"MLP(sizes={list(self.sizes)}, activation={self.activation!r}, dtype={np.dtype(self.dtype).name})"

    # -- forward ------------------------------------------------------------------------------
    def _forward_cache(self, X: np.ndarray) -> ForwardCache:
        zs, acts = [], [X]
        last = len(self.params) - 1
        for l, (W, b) in enumerate(self.params):
            z = acts[-1] @ W.T + b  # row form of z^l = W_l a^{l-1} + b_l (Eqs. 2.1.11, 2.1.25)
            zs.append(z)
            acts.append(z if l == last else _forward_act(self.activation, z, self.alpha))
        return ForwardCache(zs, acts)

    def forward_cache(self, X) -> ForwardCache:
        """Forward pass keeping every pre-activation z and activation a (for backprop and statistics)."""
        return self._forward_cache(_as_batch(X, self.n_in, "X", self.dtype))

    def forward(self, X) -> np.ndarray:
        """Network output Ŷ of shape (N, n_out) for the inputs X of shape (N, n_in) (Eq. 2.1.11)."""
        return self.forward_cache(X).a[-1]

    __call__ = forward

    # -- backward -----------------------------------------------------------------------------
    def backward(self, cache: ForwardCache, grad_output) -> list[tuple[np.ndarray, np.ndarray]]:
        """Gradients of a loss J w.r.t. every (W, b), given ``grad_output`` = ∂J/∂Ŷ of shape (N, n_out).

        Vectorized Eqs. 2.1.30–2.1.35. With δ^l = ∂J/∂z^l (one row per sample):

        * output layer (linear, h' = 1): δ^L = ∂J/∂Ŷ, the factor 2(ŷ − y) of Eqs. 2.1.30c/2.1.31c;
        * ∂J/∂W_l = (δ^l)ᵀ a^{l−1} summed over the rows (Eqs. 2.1.30, 2.1.32) and
          ∂J/∂b_l = Σ_rows δ^l (Eqs. 2.1.31, 2.1.35);
        * going down one layer, ∂J/∂a^{l−1} = δ^l W_l (Eq. 2.1.33c) and
          δ^{l−1} = ∂J/∂a^{l−1} ⊙ h'(z^{l−1}) (Eqs. 2.1.32b, 2.1.34).

        The sum over rows is the sum over the minibatch of Eq. 2.1.21b: any 1/N factor belongs to
        ``grad_output``.
        """
        if not isinstance(cache, ForwardCache) or len(cache.z) != self.depth:
            raise TypeError("cache must be the ForwardCache returned by this MLP's forward_cache")
        N = cache.a[0].shape[0]
        delta = as_finite_array(grad_output, "grad_output", self.dtype)
        if delta.shape != (N, self.n_out):
            raise ValueError(f"grad_output must have shape ({N}, {self.n_out}) like the output; got {delta.shape}")
        grads: list[tuple[np.ndarray, np.ndarray]] = [None] * self.depth  # type: ignore[list-item]
        for l in range(self.depth - 1, -1, -1):
            W = self.params[l][0]
            grads[l] = (delta.T @ cache.a[l], delta.sum(axis=0))
            if l:
                delta = (delta @ W) * _derivative_act(self.activation, cache.z[l - 1], cache.a[l], self.alpha)
        return grads


def _check_dtype(dtype):
    try:
        dt = np.dtype(dtype)
    except TypeError as err:
        raise TypeError(f"dtype must be float32 or float64; got {dtype!r}") from err
    if dt.type not in _DTYPES:
        raise TypeError(f"dtype must be float32 or float64; got {dt.name}")
    return dt.type


def _check_mlp(mlp) -> MLP:
    if not isinstance(mlp, MLP):
        raise TypeError(f"mlp must be an nn_scratch.MLP; got {type(mlp).__name__}")
    return mlp


def _check_xy(mlp: MLP, X, Y) -> tuple[np.ndarray, np.ndarray]:
    X = _as_batch(X, mlp.n_in, "X", mlp.dtype)
    Y = _as_batch(Y, mlp.n_out, "Y", mlp.dtype)
    if Y.shape[0] != X.shape[0]:
        raise ValueError(f"X and Y must have the same number of rows (samples); got {X.shape[0]} and {Y.shape[0]}")
    return X, Y


# --------------------------------------------------------------------------------------------
# losses (Eqs. 2.1.15–2.1.19)
# --------------------------------------------------------------------------------------------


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
    mlp = _check_mlp(mlp)
    X, Y = _check_xy(mlp, X, Y)
    lam = as_real(weight_decay, "weight_decay", low=0)
    cache = mlp._forward_cache(X)
    residual = cache.a[-1] - Y
    N = X.shape[0]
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
    mlp = _check_mlp(mlp)
    X, Y = _check_xy(mlp, X, Y)
    sigma = as_real(sigma, "sigma", low=0, low_open=True)
    cache = mlp._forward_cache(X)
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
    mlp = _check_mlp(mlp)
    if mlp.dtype is not np.float64:
        raise TypeError("gradient_check needs a float64 MLP (finite differences are meaningless in float32)")
    eps = as_real(eps, "eps", low=0, low_open=True)
    X, Y = _check_xy(mlp, X, Y)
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


# --------------------------------------------------------------------------------------------
# optimizers (Eqs. 2.1.20–2.1.24) and Adam
# --------------------------------------------------------------------------------------------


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
    mlp = _check_mlp(mlp)
    X, Y = _check_xy(mlp, X, Y)
    optimizer = _check_optimizer(optimizer)
    epochs = as_count(epochs, "epochs")
    lam = as_real(weight_decay, "weight_decay", low=0)
    has_val = X_val is not None or Y_val is not None
    if has_val:
        X_val, Y_val = _check_xy(mlp, X_val, Y_val)
    hist = TrainHistory()

    def record():
        hist.epoch_loss.append(mse_loss_and_grads(mlp, X, Y, lam)[0])
        if has_val:
            hist.val_loss.append(mse(mlp._forward_cache(X_val).a[-1], Y_val))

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
        C = _as_batch(samples, 2, "samples")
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
