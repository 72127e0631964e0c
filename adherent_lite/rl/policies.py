"""Actor and critic networks for continuous control (thesis §2.2.1 Eqs. 2.2.8-2.2.9, §4.2.2).

Taught in ``book/05_policy_gradients_ppo.ipynb``.

* :func:`mlp` — a feedforward network (Eq. 2.1.11): hidden layers with ReLU / tanh / ELU, a linear
  output layer (Eq. 2.1.5), orthogonal initialization.
* :class:`GaussianPolicy` — the diagonal Gaussian policy ``pi_theta(a|s) = N(a; mu_theta(s), diag sigma^2)``
  of Eq. (2.2.9): an MLP gives the mean, the log standard deviation is one state-independent vector,
  either *fixed* (``learn_std=False``, the fixed covariance of Eq. 2.2.8) or *learned* with the rest
  of theta (the usual PPO choice, RLlib's ``free_log_std``).
* :class:`ValueNet` — the critic ``V_phi(s)``. Actor and critic are separate networks that share no
  layer, as in §4.2.2 (Table 4.3 setting: two hidden layers of 512 and 128 ReLU units each).
* :func:`to_env_action` — how an unbounded Gaussian sample ``u`` reaches a bounded
  ``gymnasium.spaces.Box``: ``"clip"`` (default; sample clipped to [low, high] when sent to the
  environment, the log-probability is the one of the unclipped sample; what SB3 and RLlib do) or
  ``"squash"`` (``low + (tanh(u) + 1)(high - low)/2``; ratios and KL divergences are unchanged,
  since the change of variables is the same for the old and new policy and cancels).
* :class:`RunningMeanStd` — running observation statistics for optional normalization.

Peer equivalent: ``stable_baselines3.common.policies.ActorCriticPolicy`` with
``DiagGaussianDistribution`` and ``net_arch=dict(pi=[...], vf=[...])``.

>>> import torch
>>> pi = GaussianPolicy(3, 1, hidden=(8, 8), seed=0)
>>> obs = torch.zeros(5, 3)
>>> pi.log_prob(obs, torch.zeros(5, 1)).shape
torch.Size([5])
"""

from __future__ import annotations

import math

import numpy as np
import torch
from torch import nn

from adherent_lite.checks import as_choice, as_count, as_finite_array, as_real

ACTIVATIONS = {"relu": nn.ReLU, "tanh": nn.Tanh, "elu": nn.ELU}
"""Hidden-layer activations accepted by :func:`mlp` (Eqs. 2.1.3, 2.1.4 and the ELU of §5.4)."""
ACTION_MODES = ("clip", "squash")
"""How :func:`to_env_action` maps a Gaussian sample into a Box action space."""


def check_sizes(hidden, name: str = "hidden") -> tuple[int, ...]:
    """A tuple of positive layer widths; TypeError for anything that is not a sequence of integers."""
    if isinstance(hidden, (int, np.integer)) or not hasattr(hidden, "__iter__"):
        raise TypeError(f"{name} must be a sequence of layer widths, e.g. (64, 64); got {hidden!r}")
    return tuple(as_count(h, f"{name} entries") for h in hidden)


def mlp(sizes, activation: str = "tanh", output_gain: float = 1.0, seed: int | None = None) -> nn.Sequential:
    """Dense network ``sizes[0] -> ... -> sizes[-1]`` with ``activation`` between layers and a linear output.

    Weights are orthogonal (gain sqrt(2) on hidden layers, ``output_gain`` on the output layer), biases
    zero, the initialization SB3 and the PPO literature use. ``seed`` makes the initialization
    reproducible without touching torch's global random state.
    """
    sizes = check_sizes(sizes, "sizes")
    if len(sizes) < 2:
        raise ValueError(f"sizes must list at least an input and an output width; got {sizes}")
    as_choice(activation, "activation", tuple(sorted(ACTIVATIONS)))
    gen = torch.Generator().manual_seed(int(seed)) if seed is not None else None
    layers: list[nn.Module] = []
    for k, (n_in, n_out) in enumerate(zip(sizes[:-1], sizes[1:])):
        lin = nn.Linear(n_in, n_out)
        last = k == len(sizes) - 2
        _orthogonal_(lin.weight, math.sqrt(2.0) if not last else float(output_gain), gen)
        nn.init.zeros_(lin.bias)
        layers.append(lin)
        if not last:
            layers.append(ACTIVATIONS[activation]())
    return nn.Sequential(*layers)


def _orthogonal_(w: torch.Tensor, gain: float, gen: torch.Generator | None) -> None:
    """In-place orthogonal init with an optional private generator (QR of a Gaussian matrix)."""
    rows, cols = w.shape
    with torch.no_grad():
        flat = torch.randn(max(rows, cols), min(rows, cols), generator=gen)
        q, r = torch.linalg.qr(flat)
        q = q * torch.sign(torch.diagonal(r))
        w.copy_(gain * (q if rows >= cols else q.T)[:rows, :cols])


class GaussianPolicy(nn.Module):
    """Diagonal Gaussian policy ``N(a; mu_theta(s), diag(sigma^2))`` (thesis Eq. 2.2.9).

    ``hidden`` and ``activation`` define the mean network; ``log_std_init`` the initial log sigma
    (state-independent, one entry per action dimension); ``learn_std`` whether sigma is learned (a
    parameter) or fixed (a buffer, exactly Eq. 2.2.8-2.2.9). The output layer starts small (gain
    0.01) so the initial mean is near zero.
    """

    def __init__(self, obs_dim: int, act_dim: int, hidden=(64, 64), activation: str = "tanh",
                 log_std_init: float = 0.0, learn_std: bool = True, seed: int | None = None):
        super().__init__()
        self.obs_dim = as_count(obs_dim, "obs_dim")
        self.act_dim = as_count(act_dim, "act_dim")
        hidden = check_sizes(hidden)
        log_std_init = as_real(log_std_init, "log_std_init", -20.0, 5.0)
        self.mean_net = mlp((self.obs_dim, *hidden, self.act_dim), activation, output_gain=0.01, seed=seed)
        log_std = torch.full((self.act_dim,), log_std_init)
        if learn_std:
            self.log_std = nn.Parameter(log_std)
        else:
            self.register_buffer("log_std", log_std)
        self.learn_std = bool(learn_std)

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        """The mean mu_theta(s), shape (N, act_dim)."""
        return self.mean_net(obs)

    def distribution(self, obs: torch.Tensor) -> torch.distributions.Normal:
        """The per-dimension Normal; sum log-probabilities over the last axis for the joint density."""
        mean = self.mean_net(obs)
        return torch.distributions.Normal(mean, self.log_std.exp().expand_as(mean))

    def log_prob(self, obs: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
        """log pi_theta(a|s) of the (unsquashed, unclipped) Gaussian samples, shape (N,)."""
        mean = self.mean_net(obs)
        return gaussian_log_prob(actions, mean, self.log_std)

    def set_std(self, std: float) -> None:
        """Set sigma to ``std`` (> 0) on every action dimension, in place (learned or not, it stays so)."""
        std = as_real(std, "std", 0.0, low_open=True)
        with torch.no_grad():
            self.log_std.fill_(math.log(std))

    def entropy(self) -> torch.Tensor:
        """Differential entropy of the Gaussian (state-independent): sum(log sigma) + m/2 log(2 pi e)."""
        return self.log_std.sum() + 0.5 * self.act_dim * math.log(2.0 * math.pi * math.e)


def gaussian_log_prob(actions: torch.Tensor, mean: torch.Tensor, log_std: torch.Tensor) -> torch.Tensor:
    """Log density of a diagonal Gaussian summed over the last axis (the log of Eq. 2.2.9)."""
    z = (actions - mean) * torch.exp(-log_std)
    return -0.5 * (z * z).sum(-1) - log_std.sum(-1) - 0.5 * actions.shape[-1] * math.log(2.0 * math.pi)


class ValueNet(nn.Module):
    """State-value network V_phi(s) (the critic of §4.2.2), output shape (N,)."""

    def __init__(self, obs_dim: int, hidden=(64, 64), activation: str = "tanh", seed: int | None = None):
        super().__init__()
        self.obs_dim = as_count(obs_dim, "obs_dim")
        self.net = mlp((self.obs_dim, *check_sizes(hidden), 1), activation, output_gain=1.0, seed=seed)

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        return self.net(obs).squeeze(-1)


def to_env_action(u: np.ndarray, low: np.ndarray, high: np.ndarray, mode: str = "clip") -> np.ndarray:
    """Map Gaussian samples ``u`` (N, m) into the box [low, high] (see the module notes on ``mode``).

    >>> to_env_action(np.array([[-3.0, 0.5]]), np.array([-2.0, -2.0]), np.array([2.0, 2.0]))
    array([[-2. ,  0.5]])
    """
    if mode == "clip":
        return np.clip(u, low, high)
    if mode == "squash":
        if not (np.all(np.isfinite(low)) and np.all(np.isfinite(high))):
            raise ValueError("action_mode='squash' needs a bounded action space (finite low and high)")
        return low + 0.5 * (np.tanh(u) + 1.0) * (high - low)
    raise ValueError(f"action_mode must be one of {ACTION_MODES}; got {mode!r}")


class RunningMeanStd:
    """Running mean and variance of vectors, merged batch by batch (Chan et al. parallel update).

    ``normalize(x) = clip((x - mean) / sqrt(var + eps), -clip, clip)``; SB3's ``VecNormalize`` uses the
    same statistics (eps 1e-8, clip 10).

    >>> rms = RunningMeanStd(2)
    >>> rms.update(np.array([[0.0, 1.0], [2.0, 3.0]]))
    >>> rms.mean, rms.var
    (array([1., 2.]), array([1., 1.]))
    """

    def __init__(self, dim: int, clip: float = 10.0, eps: float = 1e-8):
        self.dim = as_count(dim, "dim")
        self.clip = as_real(clip, "clip", 0.0, low_open=True)
        self.eps = as_real(eps, "eps", 0.0, low_open=True)
        self.mean = np.zeros(self.dim)
        self.var = np.ones(self.dim)
        self.count = 0.0

    def update(self, x) -> None:
        x = as_finite_array(x, "x", ndim=(2,))
        if x.shape[1] != self.dim:
            raise ValueError(f"x must have shape (N, {self.dim}); got {x.shape}")
        n = x.shape[0]
        if n == 0:
            return
        self._combine(float(n), x.mean(axis=0), x.var(axis=0))

    def merge(self, other: "RunningMeanStd") -> None:
        """Add the statistics of ``other`` (vectors seen elsewhere, e.g. by another rollout worker).

        Chan, Golub and LeVeque's pairwise combination, the same arithmetic as :meth:`update`: merging
        the statistics of disjoint sets gives those of their union, whatever the grouping.

        >>> a, b, both = RunningMeanStd(1), RunningMeanStd(1), RunningMeanStd(1)
        >>> a.update(np.array([[1.0], [2.0]])); b.update(np.array([[4.0]])); a.merge(b)
        >>> both.update(np.array([[1.0], [2.0], [4.0]]))
        >>> a.count, bool(np.allclose(a.mean, both.mean) and np.allclose(a.var, both.var))
        (3.0, True)
        """
        if not isinstance(other, RunningMeanStd) or other.dim != self.dim:
            got = f"dim {other.dim}" if isinstance(other, RunningMeanStd) else type(other).__name__
            raise ValueError(f"other must be a RunningMeanStd of dim {self.dim}; got {got}")
        if other.count > 0:
            self._combine(other.count, other.mean, other.var)

    def _combine(self, n: float, b_mean: np.ndarray, b_var: np.ndarray) -> None:
        if self.count == 0:
            self.mean, self.var, self.count = b_mean.copy(), b_var.copy(), n
            return
        tot = self.count + n
        delta = b_mean - self.mean
        self.mean = self.mean + delta * n / tot
        self.var = (self.var * self.count + b_var * n + delta**2 * self.count * n / tot) / tot
        self.count = tot

    def normalize(self, x: np.ndarray) -> np.ndarray:
        return np.clip((x - self.mean) / np.sqrt(self.var + self.eps), -self.clip, self.clip)

    def state_dict(self) -> dict:
        return {"mean": torch.from_numpy(self.mean.copy()), "var": torch.from_numpy(self.var.copy()),
                "count": self.count, "clip": self.clip, "eps": self.eps}

    def load_state_dict(self, state: dict) -> None:
        mean, var = np.asarray(state["mean"], float), np.asarray(state["var"], float)
        if mean.shape != (self.dim,) or var.shape != (self.dim,):
            raise ValueError(f"observation statistics must have shape ({self.dim},); got {mean.shape}")
        self.mean, self.var = mean, var
        self.count, self.clip, self.eps = float(state["count"]), float(state["clip"]), float(state["eps"])
