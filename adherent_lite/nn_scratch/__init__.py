"""Feedforward networks and backpropagation from scratch, in numpy only (thesis §2.1).

Taught in ``book/04_backprop_from_scratch.ipynb``. One module per step of the chapter, each readable
on its own, in the order the notebook meets them:

======================  ==========================================================================
``activations``         :func:`sigmoid`, :func:`tanh`, :func:`relu`, :func:`elu`, :func:`linear`
                        (Eqs. 2.1.2–2.1.6) and their derivatives, :func:`softmax` and its backward
                        pass, the normalized initialization :func:`glorot_bound` (Eq. 2.1.23, erratum)
``mlp``                 :class:`MLP` (Eqs. 2.1.8–2.1.11) and its backward pass :meth:`MLP.backward`
                        (Eqs. 2.1.30–2.1.35), vectorized over a minibatch
``losses``              :func:`mse_loss_and_grads` (Eqs. 2.1.18–2.1.19), :func:`gaussian_nll`
                        (Eqs. 2.1.15–2.1.17, erratum) and :func:`gradient_check`
``optimizers``          :class:`SGD` (Eqs. 2.1.20–2.1.22), :func:`linear_lr_decay` (Eq. 2.1.24),
                        :class:`Adam`
``training``            :func:`train`, :func:`minibatch_indices`, and the 2D toy loss of the GD vs
                        SGD picture (:func:`toy_loss_2d`, :func:`minimize_path`, Fig. 2.4 analogue)
======================  ==========================================================================

Everything public is importable from here (``from adherent_lite.nn_scratch import MLP``).
Row convention: a batch ``X`` has one sample per row, shape (N, n_in).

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

from adherent_lite.nn_scratch.activations import (
    ACTIVATIONS,
    INITS,
    activation,
    activation_derivative,
    elu,
    glorot_bound,
    glorot_uniform,
    linear,
    relu,
    sigmoid,
    softmax,
    softmax_backward,
    tanh,
)
from adherent_lite.nn_scratch.losses import (
    GradientCheck,
    gaussian_nll,
    gaussian_nll_and_grads,
    gradient_check,
    mse,
    mse_loss_and_grads,
)
from adherent_lite.nn_scratch.mlp import MLP, ForwardCache
from adherent_lite.nn_scratch.optimizers import SGD, Adam, linear_lr_decay
from adherent_lite.nn_scratch.training import (
    TrainHistory,
    make_toy_samples_2d,
    minimize_path,
    minibatch_indices,
    toy_loss_2d,
    train,
)

__all__ = [
    "ACTIVATIONS", "INITS", "activation", "activation_derivative", "sigmoid", "tanh", "relu", "elu", "linear",
    "softmax", "softmax_backward", "glorot_bound", "glorot_uniform",
    "MLP", "ForwardCache",
    "mse", "mse_loss_and_grads", "gaussian_nll", "gaussian_nll_and_grads", "GradientCheck", "gradient_check",
    "SGD", "Adam", "linear_lr_decay",
    "train", "TrainHistory", "minibatch_indices", "make_toy_samples_2d", "toy_loss_2d", "minimize_path",
]
