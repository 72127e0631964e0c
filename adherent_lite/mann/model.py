"""Mode-Adaptive Neural Network (thesis §5.1.2, Fig. 5.2) in torch.

Taught in ``book/08_mann.ipynb``.

Two fully connected networks:

* the **gating network** (GN, Eq. 5.1.5) maps the gating input x̂ to K blending coefficients
  θ = softmax(W'₂ ELU(W'₁ ELU(W'₀ x̂ + b'₀) + b'₁) + b'₂), with hidden width h' = 32;
* the **motion prediction network** (MPN, Eq. 5.1.2) y = W₂ ELU(W₁ ELU(W₀ x + b₀) + b₁) + b₂,
  hidden width h = 512, linear output, whose weights are blended *per sample and per layer* from
  K experts, Eq. (5.1.7): W = Σₖ θₖ Wₖ, b = Σₖ θₖ bₖ.

Both have three layers of weights, as Eqs. (5.1.3) and (5.1.6) list them (W₀, W₁, W₂: two hidden
layers of units); the thesis text's "three hidden layers" counts those weight layers. ``hidden``
and ``gating_hidden`` change the widths and depths.

Gating input: thesis §5.4 feeds the GN the *full* input x ("motivated by empirical results")
rather than a subset x̂, so ``gating_indices=None`` (the default) means all 137 columns; a tuple
of column indices selects a subset x̂ (as in the original MANN, which gated on foot velocities).

Blending without per-sample weight matrices: a blended layer is linear in the experts, so
(Σₖ θₖ Wₖ) h + Σₖ θₖ bₖ = Σₖ θₖ (Wₖ h + bₖ). :class:`BlendedLinear` computes all K experts' outputs
with one matrix product (the experts stacked along their output dimension, a view of the (K, out,
in) weight) and blends them with θ: K times a plain layer's work, and never an (N, out, in) tensor.

Normalization: the network itself works on z-scored features; ``x_mean``, ``x_std``, ``y_mean``,
``y_std`` are buffers saved with the weights (set from the training split, :meth:`MANN.set_normalization`)
and :meth:`MANN.predict` applies them, so callers pass and receive physical units.

Residual outputs (ours, off by default; ``residual``): for (output, input) column pairs — the
joint positions s_i and s_{i−1} — the network and ``y_mean``/``y_std`` model the *change*
s_i − s_{i−1} and :meth:`MANN.predict` adds s_{i−1} back, so Eq. (5.4.2)'s output is unchanged.
Why we tried it: predicting s_i itself, the trained network's one-step error on still frames is
~0.8° on the worst joint per 60 Hz frame (the scale of the motion between frames), and the change
between frames has a scale ten times smaller (0.49° against 4.9° for the posture, shared over the
joints). Measured: it does not make the generator stop; without input noise the posture drifts
(the knees folded to −120° in 8 s), with noise it walks at half speed (``mann.stopping``, "Why
a one-step model does not stop").

Dropout: keep probability 0.7 (drop 0.3) on the input of every layer of both networks, active in
train mode only.

>>> import numpy as np
>>> net = MANN(input_size=5, output_size=3, n_experts=2, hidden=(8, 8), gating_hidden=(4, 4))
>>> net.predict(np.zeros((2, 5))).shape, net.n_experts
((2, 3), 2)
"""

from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np
import torch
from torch import nn
from torch.nn import functional as F

from adherent_lite.atomic_files import atomic_torch_save
from adherent_lite.checks import as_count, as_finite_array, as_real

FORMAT = "adherent_lite.mann"
FORMAT_VERSION = 1
INPUT_SIZE = 137   # Eq. (5.4.1)
OUTPUT_SIZE = 101  # Eq. (5.4.2)


class BlendedLinear(nn.Module):
    """K expert linear layers blended per sample: y = (Σₖ θₖ Wₖ) x + Σₖ θₖ bₖ (Eq. 5.1.7).

    ``weight`` is (K, out, in), ``bias`` (K, out); each expert is initialized like ``nn.Linear``.
    """

    def __init__(self, in_features: int, out_features: int, n_experts: int):
        super().__init__()
        self.in_features, self.out_features, self.n_experts = in_features, out_features, n_experts
        bound = 1.0 / math.sqrt(in_features)
        self.weight = nn.Parameter(torch.empty(n_experts, out_features, in_features).uniform_(-bound, bound))
        self.bias = nn.Parameter(torch.empty(n_experts, out_features).uniform_(-bound, bound))

    def forward(self, x: torch.Tensor, theta: torch.Tensor) -> torch.Tensor:
        n = x.shape[0]
        every = F.linear(x, self.weight.reshape(self.n_experts * self.out_features, self.in_features))
        every = every.reshape(n, self.n_experts, self.out_features) + self.bias  # each expert's W_k x + b_k
        return (theta.unsqueeze(1) @ every).squeeze(1)  # Σ_k θ_k (W_k x + b_k)

    def extra_repr(self) -> str:
        return f"in_features={self.in_features}, out_features={self.out_features}, n_experts={self.n_experts}"


class MANN(nn.Module):
    """The MANN of thesis Fig. 5.2 (see the module docstring for the equations and conventions).

    ``forward(x)`` and :meth:`gate` take z-scored inputs (torch, (N, input_size)); :meth:`predict`
    takes and returns physical units (numpy). ``.n_experts``, ``.input_size``, ``.output_size`` and
    ``.config`` (the constructor arguments, saved with the weights) describe the architecture.
    """

    def __init__(self, input_size: int = INPUT_SIZE, output_size: int = OUTPUT_SIZE, n_experts: int = 4,
                 hidden: tuple[int, ...] = (512, 512), gating_hidden: tuple[int, ...] = (32, 32),
                 keep_prob: float = 0.7, gating_indices: tuple[int, ...] | None = None,
                 residual: list[tuple[int, int]] | None = None):
        super().__init__()
        self.input_size = as_count(input_size, "input_size")
        self.output_size = as_count(output_size, "output_size")
        self.n_experts = as_count(n_experts, "n_experts")
        hidden = tuple(as_count(h, "hidden widths") for h in hidden)
        gating_hidden = tuple(as_count(h, "gating_hidden widths") for h in gating_hidden)
        keep_prob = as_real(keep_prob, "keep_prob", low=0, high=1, low_open=True)
        if gating_indices is not None:
            gating_indices = tuple(int(i) for i in gating_indices)
            if not gating_indices or min(gating_indices) < 0 or max(gating_indices) >= self.input_size:
                raise ValueError(f"gating_indices must be non-empty column indices in [0, {self.input_size}); "
                                 f"got {gating_indices}")
        self.config = {"input_size": self.input_size, "output_size": self.output_size, "n_experts": self.n_experts,
                       "hidden": list(hidden), "gating_hidden": list(gating_hidden), "keep_prob": keep_prob,
                       "gating_indices": None if gating_indices is None else list(gating_indices)}
        if residual is not None:  # only when used: files of the thesis' architecture keep their config
            pairs = np.asarray(residual, dtype=int).reshape(-1, 2)
            if (len(pairs) == 0 or pairs[:, 0].min() < 0 or pairs[:, 0].max() >= self.output_size
                    or pairs[:, 1].min() < 0 or pairs[:, 1].max() >= self.input_size
                    or len(set(pairs[:, 0].tolist())) != len(pairs)):
                raise ValueError("residual must be distinct (output column, input column) pairs within "
                                 f"[0, {self.output_size}) x [0, {self.input_size})")
            self.config["residual"] = pairs.tolist()
        pairs = np.asarray(self.config.get("residual", np.zeros((0, 2))), dtype=int).reshape(-1, 2)
        self._residual_y, self._residual_x = pairs[:, 0], pairs[:, 1]
        self.dropout = nn.Dropout(1.0 - keep_prob)
        gate_in = self.input_size if gating_indices is None else len(gating_indices)
        widths = (gate_in, *gating_hidden, self.n_experts)
        self.gating = nn.ModuleList(nn.Linear(a, b) for a, b in zip(widths[:-1], widths[1:]))
        widths = (self.input_size, *hidden, self.output_size)
        self.layers = nn.ModuleList(BlendedLinear(a, b, self.n_experts) for a, b in zip(widths[:-1], widths[1:]))
        self.register_buffer("gating_index", torch.arange(self.input_size) if gating_indices is None
                             else torch.tensor(gating_indices, dtype=torch.long), persistent=False)
        for name, size in (("x_mean", self.input_size), ("y_mean", self.output_size)):
            self.register_buffer(name, torch.zeros(size))
        for name, size in (("x_std", self.input_size), ("y_std", self.output_size)):
            self.register_buffer(name, torch.ones(size))

    # -- networks (z-scored tensors) -------------------------------------------------------------
    def gate(self, x: torch.Tensor) -> torch.Tensor:
        """Blending coefficients θ (N, K) of Eq. (5.1.5) for z-scored inputs x (N, input_size)."""
        h = x if self.config["gating_indices"] is None else x.index_select(1, self.gating_index)
        for i, layer in enumerate(self.gating):
            h = layer(self.dropout(h) if self.training else h)
            if i < len(self.gating) - 1:
                h = F.elu(h)
        return torch.softmax(h, dim=1)

    def motion(self, x: torch.Tensor, theta: torch.Tensor) -> torch.Tensor:
        """MPN output (N, output_size), Eq. (5.1.2), with the experts blended by θ (N, K)."""
        h = x
        for i, layer in enumerate(self.layers):
            h = layer(self.dropout(h) if self.training else h, theta)
            if i < len(self.layers) - 1:
                h = F.elu(h)
        return h

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """z-scored output (N, output_size) for z-scored input (N, input_size)."""
        if x.ndim != 2 or x.shape[1] != self.input_size:
            raise ValueError(f"x must have shape (N, {self.input_size}); got {tuple(x.shape)}")
        return self.motion(x, self.gate(x))

    # -- physical units (numpy) ------------------------------------------------------------------
    def set_normalization(self, x_mean, x_std, y_mean, y_std, min_std: float = 1e-6) -> None:
        """Store the z-score statistics (from the training split only). A std below ``min_std``
        marks a constant feature: an input's (e.g. the current position p^r, always 0 in the local
        frame) is set to 1, so it passes through centred instead of being divided by zero; an
        output's (e.g. a joint the data never moves) is set to ``min_std``, so the prediction is
        its mean and the network's residual on it (trained towards 0) is not scaled up to radians."""
        for name, value, size in (("x_mean", x_mean, self.input_size), ("x_std", x_std, self.input_size),
                                  ("y_mean", y_mean, self.output_size), ("y_std", y_std, self.output_size)):
            arr = as_finite_array(value, name, ndim=(1,))
            if arr.shape != (size,):
                raise ValueError(f"{name} must have shape ({size},); got {arr.shape}")
            if name.endswith("std"):
                if np.any(arr < 0):
                    raise ValueError(f"{name} must be >= 0")
                arr = np.where(arr < min_std, 1.0 if name == "x_std" else min_std, arr)
            getattr(self, name).copy_(torch.from_numpy(arr.astype(np.float32)))

    def residual_target(self, X: np.ndarray, Y: np.ndarray) -> np.ndarray:
        """The physical targets the network and ``y_mean``/``y_std`` model: Y with each residual output
        column replaced by its difference from its input column (a copy; Y itself without a residual)."""
        if not len(self._residual_y):
            return Y
        Y = np.array(Y, dtype=float)
        Y[:, self._residual_y] -= X[:, self._residual_x]
        return Y

    def add_residual(self, y: np.ndarray, x: np.ndarray) -> np.ndarray:
        """Inverse of :meth:`residual_target` on physical outputs y (N, output_size) or (output_size,)
        for inputs x of the same rows, in place; returns y."""
        if len(self._residual_y):
            y[..., self._residual_y] += x[..., self._residual_x]
        return y

    def normalize_x(self, X: np.ndarray) -> torch.Tensor:
        """z-scored float32 tensor of a checked (N, input_size) array of physical inputs."""
        return (torch.from_numpy(check_features(X, self.input_size, "X").astype(np.float32)) - self.x_mean) / self.x_std

    def predict(self, X, return_blending: bool = False):
        """Outputs (N, output_size) in physical units for inputs X (N, input_size) (one row: (input_size,)
        gives (output_size,)); eval mode, no grad, normalization applied inside. With
        ``return_blending`` also the blending coefficients θ (N, K)."""
        single = np.ndim(X) == 1
        X = np.atleast_2d(X) if single else X
        was_training = self.training
        self.eval()
        try:
            with torch.no_grad():
                x = self.normalize_x(X)
                theta = self.gate(x)
                y = self.motion(x, theta) * self.y_std + self.y_mean
        finally:
            self.train(was_training)
        y, theta = y.numpy().astype(np.float64), theta.numpy().astype(np.float64)
        self.add_residual(y, np.asarray(X, dtype=np.float64))
        if single:
            y, theta = y[0], theta[0]
        return (y, theta) if return_blending else y

    # -- persistence ------------------------------------------------------------------------------
    def save(self, path: str | os.PathLike, metadata: dict | None = None) -> Path:
        """Write weights, statistics, architecture and ``metadata`` (JSON-like: provenance) atomically."""
        return atomic_torch_save({"format": FORMAT, "version": FORMAT_VERSION, "config": self.config,
                                  "state_dict": self.state_dict(), "metadata": dict(metadata or {})}, path)

    def load_weights(self, path_or_checkpoint) -> None:
        """Load weights saved by :meth:`save` into this model; ValueError when they were saved for
        another architecture (other K, widths, sizes or gating input)."""
        ckpt = _read(path_or_checkpoint)
        if ckpt["config"] != self.config:
            diff = {k: (ckpt["config"].get(k), v) for k, v in self.config.items() if ckpt["config"].get(k) != v}
            raise ValueError("the weights were saved for another MANN architecture; (saved, this model): "
                             + ", ".join(f"{k}: {a} vs {b}" for k, (a, b) in diff.items()))
        self.load_state_dict(ckpt["state_dict"])
        self.metadata = ckpt.get("metadata", {})


class SamplePredictor:
    """One sample at a time through a MANN in eval mode, for the generator's 60 Hz loop (thesis §5.4):
    ``predictor(x)`` → ``(y, theta, y_z)``, the physical output (output_size,) float64, θ (K,) float64
    and the z-scored output (output_size,) float32, for one physical input x (input_size,) float64
    that the caller has checked (finite, right size).

    The network of :meth:`MANN.predict` — gating, then per layer every expert's output from one
    matrix product with the experts stacked (as :class:`BlendedLinear` does), the expert biases
    added, the K outputs blended with θ (Eq. 5.1.7), ELU — in float32 numpy on views of the model's
    tensors (so in-place changes of the weights and statistics, ``load_weights`` and
    ``set_normalization``, carry over; replaced parameters do not). Dropout is never applied.
    The numbers equal :meth:`MANN.predict`'s to float32 rounding (tested: relative 1e-5), not bit
    for bit: for a single row numpy's matrix-vector product (BLAS ``sgemv``) sums in another order
    than torch's kernels. It is why this class exists: on one core, measured in one run
    (``benchmarks/bench_mann.py``), the three expert products of the thesis-sized network take
    0.037 + 0.018 + 0.01 ms as ``sgemv`` against 0.13 ms for the 2048 × 512 one alone through
    ``torch.nn.functional.linear`` or ``torch.mv``, and the whole network 0.19 ms against 0.35 ms
    through torch's kernels with the module overhead already removed; torch also adds a few
    microseconds of dispatch to each of the ~25 small operations of one sample.
    """

    def __init__(self, model: MANN):
        if not isinstance(model, MANN):
            raise TypeError(f"model must be a MANN; got {type(model).__name__}")
        self.model = model
        self._gating = [(layer.weight.detach().numpy(), layer.bias.detach().numpy()) for layer in model.gating]
        self._layers = [(layer.weight.detach().numpy().reshape(layer.n_experts * layer.out_features, layer.in_features),
                         layer.bias.detach().numpy(), layer.n_experts, layer.out_features) for layer in model.layers]
        self._x_mean, self._x_std, self._y_mean, self._y_std = (
            getattr(model, name).detach().numpy() for name in ("x_mean", "x_std", "y_mean", "y_std"))
        indices = model.config["gating_indices"]
        self._gating_index = None if indices is None else np.array(indices)

    def __call__(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        xn = (x.astype(np.float32) - self._x_mean) / self._x_std  # normalize_x
        h = xn if self._gating_index is None else xn[self._gating_index]
        last = len(self._gating) - 1
        for i, (weight, bias) in enumerate(self._gating):  # MANN.gate
            h = weight @ h + bias
            if i < last:
                h = _elu(h)
        e = np.exp(h - h.max())
        theta = e / e.sum()  # softmax
        h, last = xn, len(self._layers) - 1
        for i, (weight, bias, k, out) in enumerate(self._layers):  # MANN.motion: Σ_k θ_k (W_k h + b_k)
            h = theta @ ((weight @ h).reshape(k, out) + bias)
            if i < last:
                h = _elu(h)
        y = self.model.add_residual((h * self._y_std + self._y_mean).astype(np.float64), x)
        return y, theta.astype(np.float64), h


def _elu(h: np.ndarray) -> np.ndarray:
    """ELU with α = 1 (``torch.nn.functional.elu``) on a float32 array."""
    return np.where(h > 0, h, np.expm1(np.minimum(h, 0)))


def _read(path_or_checkpoint) -> dict:
    if isinstance(path_or_checkpoint, dict):
        ckpt = path_or_checkpoint
    else:
        ckpt = torch.load(Path(path_or_checkpoint), map_location="cpu", weights_only=True)
    if not isinstance(ckpt, dict) or ckpt.get("format") != FORMAT or ckpt.get("version") != FORMAT_VERSION:
        raise ValueError(f"{path_or_checkpoint} is not a MANN file ({FORMAT} version {FORMAT_VERSION})")
    return ckpt


def load_mann(path: str | os.PathLike) -> MANN:
    """Rebuild the MANN saved by :meth:`MANN.save` (architecture from the file), in eval mode;
    its provenance is in ``.metadata``."""
    ckpt = _read(path)
    model = MANN(**ckpt["config"])
    model.load_weights(ckpt)
    return model.eval()


PRETRAINED = ("mann", "mann_icub_v2_7.pt")
PRETRAINED_CROUCHING = ("mann", "mann_icub_v2_7_crouching.pt")


def load_pretrained_mann(crouching: bool = False) -> MANN:
    """The MANN shipped in ``data/mann/`` (provenance in ``data/README.md`` and in ``.metadata``):
    the upright one of chapter 8 (137 → 101), or with ``crouching`` the one trained on upright and
    crouched walking with the head features of thesis §6.3.2 (161 → 113; chapter 10)."""
    from adherent_lite.budget import data_path

    if not isinstance(crouching, (bool, np.bool_)):
        raise TypeError(f"crouching must be True or False; got {crouching!r}")
    return load_mann(data_path(*(PRETRAINED_CROUCHING if crouching else PRETRAINED)))


def check_features(X, size: int, name: str) -> np.ndarray:
    """X as a finite float64 (N, size) array; ValueError naming ``name`` otherwise."""
    X = as_finite_array(X, name, ndim=(2,))
    if X.shape[1] != size or X.shape[0] < 1:
        raise ValueError(f"{name} must have shape (N, {size}) with N >= 1; got {X.shape}")
    return X
