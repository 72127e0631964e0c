"""The multi-layer perceptron and its backward pass, in numpy only (thesis §2.1.1–2.1.3).

Taught in ``book/04_backprop_from_scratch.ipynb``. Layer ``l`` of an :class:`MLP` holds ``W_l`` of
shape (out, in) and ``b_l`` of shape (out,) exactly as in Eqs. 2.1.8–2.1.10, so one sample is mapped
by ``y = W_3 h(W_2 h(W_1 x + b_1) + b_2) + b_3`` (Eq. 2.1.11): hidden layers use the activation
``h``, the output layer is linear (Eq. 2.1.5). :meth:`MLP.backward` is Eqs. 2.1.30–2.1.35
vectorized over a minibatch.

Row convention: a batch ``X`` has one sample per row, shape (N, n_in); a layer therefore computes
``Z = A W^T + b`` (the transpose of Eq. 2.1.11 applied to every row).

Peer: ``torch.nn.Sequential(Linear, Tanh, ..., Linear)``; ``torch.nn.Linear.weight`` has the same
(out, in) layout, so weights copy over unchanged.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from adherent_lite.checks import as_count, as_finite_array, as_real, as_rng
from adherent_lite.nn_scratch.activations import INITS, activate, activate_grad, check_activation, glorot_uniform

_DTYPES = (np.float32, np.float64)


def as_batch(x, n_cols: int, name: str, dtype=np.float64) -> np.ndarray:
    """A finite (N, n_cols) float array with N >= 1."""
    arr = as_finite_array(x, name, dtype)
    if arr.ndim != 2 or arr.shape[1] != n_cols or arr.shape[0] < 1:
        hint = f"; use {name}[None, :] for a single sample" if arr.shape == (n_cols,) else ""
        raise ValueError(f"{name} must have shape (N, {n_cols}) with N >= 1; got {arr.shape}{hint}")
    return arr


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
        self.activation = check_activation(activation)
        self.alpha = as_real(alpha, "alpha", low=0, low_open=True)
        if init not in INITS:
            raise ValueError(f"unknown init {init!r}; expected one of {', '.join(INITS)}")
        self.dtype = check_dtype(dtype)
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
        mlp.activation = check_activation(activation)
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
    def forward_cache(self, X) -> ForwardCache:
        """Forward pass keeping every pre-activation z and activation a (for backprop and statistics)."""
        zs, acts = [], [as_batch(X, self.n_in, "X", self.dtype)]
        last = len(self.params) - 1
        for l, (W, b) in enumerate(self.params):
            z = acts[-1] @ W.T + b  # row form of z^l = W_l a^{l-1} + b_l (Eqs. 2.1.11, 2.1.25)
            zs.append(z)
            acts.append(z if l == last else activate(self.activation, z, self.alpha))
        return ForwardCache(zs, acts)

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
                delta = (delta @ W) * activate_grad(self.activation, cache.z[l - 1], cache.a[l], self.alpha)
        return grads


def check_dtype(dtype):
    """The numpy scalar type float32 or float64 named by ``dtype``, else a TypeError."""
    try:
        dt = np.dtype(dtype)
    except TypeError as err:
        raise TypeError(f"dtype must be float32 or float64; got {dtype!r}") from err
    if dt.type not in _DTYPES:
        raise TypeError(f"dtype must be float32 or float64; got {dt.name}")
    return dt.type


def check_mlp(mlp) -> MLP:
    """``mlp`` if it is an :class:`MLP`, else a TypeError."""
    if not isinstance(mlp, MLP):
        raise TypeError(f"mlp must be an nn_scratch.MLP; got {type(mlp).__name__}")
    return mlp


def check_targets(mlp: MLP, Y, n_rows: int) -> np.ndarray:
    """Targets Y of shape (n_rows, n_out) in the network's dtype, for inputs with ``n_rows`` rows."""
    Y = as_batch(Y, mlp.n_out, "Y", mlp.dtype)
    if Y.shape[0] != n_rows:
        raise ValueError(f"X and Y must have the same number of rows (samples); got {n_rows} and {Y.shape[0]}")
    return Y


def check_xy(mlp: MLP, X, Y) -> tuple[np.ndarray, np.ndarray]:
    """Inputs (N, n_in) and targets (N, n_out) of ``mlp``, validated and in its dtype."""
    X = as_batch(X, mlp.n_in, "X", mlp.dtype)
    return X, check_targets(mlp, Y, X.shape[0])
