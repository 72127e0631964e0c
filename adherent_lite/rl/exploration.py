"""Temporally correlated exploration noise for PPO rollouts (ours; the thesis explores with white noise).

A Gaussian policy explores by adding ``std * eps_t`` to its mean action. With white noise the
``eps_t`` of consecutive steps are independent; a velocity-commanded robot integrates them into a
jitter of the joint references that averages out within a few agent steps, so it rarely tries a
sustained motion such as lifting a leg. *Colored* noise keeps every ``eps_t`` a standard normal
but correlates it in time, with a power spectral density proportional to ``f ** -beta``:
``beta = 0`` is white noise, ``beta = 1`` pink noise (Eberhard et al., "Pink noise is all you
need", ICLR 2023), ``beta = 2`` red (Brownian-like) noise.

:func:`colored_noise` draws such sequences by shaping the spectrum of Gaussian noise (Timmer and
König, 1995) and dividing by their exact standard deviation, so that every sample is N(0, 1).
PPO's likelihood ratios only use each action's marginal density, which stays the policy's
Gaussian; what changes is which actions are tried in a row.
"""

from __future__ import annotations

import math

import torch

from adherent_lite.checks import as_count, as_real

MAX_BETA = 3.0
"""Largest spectral exponent accepted (beyond it, the lowest frequency dominates every sequence)."""


def colored_noise(beta: float, n_series: int, length: int, generator: torch.Generator | None = None) -> torch.Tensor:
    """``n_series`` independent sequences of ``length`` samples with spectrum ~ ``f ** -beta``, shape (n_series, length).

    Every sample is exactly N(0, 1) (the sequences are Gaussian and stationary; their variance is
    computed from the shaping, not estimated). Frequencies below ``1 / length`` are cut off (the
    zero-frequency term gets the weight of the lowest one). ``beta = 0`` gives independent samples.

    >>> x = colored_noise(1.0, 2000, 256, torch.Generator().manual_seed(0))
    >>> x.shape, round(float(x.var()), 1)
    (torch.Size([2000, 256]), 1.0)
    >>> lag1 = float((x[:, 1:] * x[:, :-1]).mean())
    >>> 0.3 < lag1 < 0.9
    True
    """
    beta = as_real(beta, "beta", 0.0, MAX_BETA)
    n_series, length = as_count(n_series, "n_series"), as_count(length, "length")
    if length < 2:
        raise ValueError(f"length must be at least 2 (a spectrum needs two samples); got {length}")
    f = torch.fft.rfftfreq(length, dtype=torch.float64)
    f[0] = f[1]
    scale = f ** (-beta / 2.0)
    real = torch.randn((n_series, f.numel()), generator=generator, dtype=torch.float64)
    imag = torch.randn((n_series, f.numel()), generator=generator, dtype=torch.float64)
    real_only = [0] + ([f.numel() - 1] if length % 2 == 0 else [])
    imag[:, real_only] = 0.0
    real[:, real_only] *= math.sqrt(2.0)
    x = torch.fft.irfft(torch.complex(real * scale, imag * scale), n=length)
    # x_t sums the two-sided spectrum: a complex term counts twice, a real one once, each with
    # variance 2 * scale^2 / length^2 (the real ones got the factor sqrt(2) above)
    terms = torch.full_like(f, 2.0)
    terms[real_only] = 1.0
    var = 2.0 * float((terms * scale ** 2).sum()) / length ** 2
    return (x / math.sqrt(var)).to(torch.float32)
