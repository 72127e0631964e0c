"""Activation functions with their derivatives, softmax, and the normalized initialization (thesis §2.1.1, §2.1.4).

Taught in ``book/04_backprop_from_scratch.ipynb``. The activations are Eqs. 2.1.2–2.1.6
(:func:`sigmoid`, :func:`tanh`, :func:`relu`, :func:`linear`, :func:`elu`); :func:`softmax` and
its backward pass serve the MANN gating network of chapter 5; :func:`glorot_bound` is the
normalized initialization of Eq. 2.1.23, with its erratum.

:func:`activate` and :func:`activate_grad` are the unchecked kernels the :class:`~adherent_lite.nn_scratch.MLP`
calls in its inner loop (its inputs are validated once, at the network boundary); everything else
validates its arguments.
"""

from __future__ import annotations

import math

import numpy as np

from adherent_lite.checks import as_count, as_finite_array, as_real, as_rng

ACTIVATIONS = ("sigmoid", "tanh", "relu", "elu", "linear")
"""Names accepted wherever an activation is chosen (Eqs. 2.1.2–2.1.6)."""


def check_activation(name) -> str:
    """``name`` if it is one of :data:`ACTIVATIONS`, else a ValueError listing them."""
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


def activate(name: str, z: np.ndarray, alpha: float) -> np.ndarray:
    """h(z) for a checked activation ``name`` and a float array ``z`` (no validation)."""
    if name == "tanh":
        return np.tanh(z)
    if name == "sigmoid":
        return _sigmoid(z)
    if name == "relu":
        return np.maximum(z, 0)
    if name == "elu":
        return _elu(z, alpha)
    return z


def activate_grad(name: str, z: np.ndarray, a: np.ndarray, alpha: float) -> np.ndarray:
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
    name = check_activation(name)
    alpha = as_real(alpha, "alpha", low=0, low_open=True)
    z = as_finite_array(z, "z")
    return activate(name, z, alpha)


def activation_derivative(name: str, z, alpha: float = 1.0) -> np.ndarray:
    """h'(z) of the activation ``name``, component-wise.

    At the kink z = 0 ReLU returns 0 and ELU returns ``alpha`` (the "otherwise" branch of
    Eqs. 2.1.4 and 2.1.6), the same one-sided choice as torch autograd.

    >>> activation_derivative("tanh", [0.0])
    array([1.])
    """
    name = check_activation(name)
    alpha = as_real(alpha, "alpha", low=0, low_open=True)
    z = as_finite_array(z, "z")
    return activate_grad(name, z, activate(name, z, alpha), alpha)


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

INITS = ("glorot", "glorot_as_printed")
"""Weight initializations of :class:`~adherent_lite.nn_scratch.MLP`: ``"glorot"`` is the correct normalized
initialization; ``"glorot_as_printed"`` uses the bound as printed in Eq. 2.1.23 and exists only to show the erratum."""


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
