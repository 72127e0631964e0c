"""Piecewise cubic polynomials shared by the DCM and swing-foot planners (thesis Eqs. 6.1.3–6.1.4).

Taught in ``book/03_lip_zmp_dcm.ipynb``.

A piecewise cubic is stored as the start times ``starts`` (P,) of its pieces and their coefficients
``coeffs`` (P, 4, d) in ascending powers of the local time τ = t − start. Evaluation is vectorized
over any number of sample times.
"""

from __future__ import annotations

import numpy as np

from adherent_lite.checks import as_array, as_positive

__all__ = ["cubic_hermite", "eval_piecewise_cubic", "piece_index"]


def cubic_hermite(p0, v0, p1, v1, duration) -> np.ndarray:
    """Coefficients (4, d) of the cubic with value/derivative (p0, v0) at τ = 0 and (p1, v1) at τ = duration.

    This is the boundary-value polynomial of Eqs. (6.1.3)–(6.1.4): a₀ = p0, a₁ = v0,
    a₂ = (3Δ − (2v0 + v1)T)/T², a₃ = (−2Δ + (v0 + v1)T)/T³ with Δ = p1 − p0.

    >>> cubic_hermite([0.0], [0.0], [1.0], [0.0], 2.0)[:, 0]
    array([ 0.  ,  0.  ,  0.75, -0.25])
    """
    p0, v0, p1, v1 = (np.atleast_1d(as_array(x, (...,), name)) for x, name in zip((p0, v0, p1, v1), ("p0", "v0", "p1", "v1")))
    T = as_positive(duration, "duration")
    delta = p1 - p0
    a2 = (3.0 * delta - (2.0 * v0 + v1) * T) / T**2
    a3 = (-2.0 * delta + (v0 + v1) * T) / T**3
    return np.stack(np.broadcast_arrays(p0, v0, a2, a3))


def piece_index(starts, t) -> np.ndarray:
    """Index of the piece containing each time: the last start <= t (the first piece before it)."""
    return np.clip(np.searchsorted(starts, t, side="right") - 1, 0, len(starts) - 1)


def eval_piecewise_cubic(starts, coeffs, t, derivatives: int = 2, piece=None):
    """Values and derivatives of a piecewise cubic at times ``t`` (N,).

    Returns (piece index (N,), [value, first, ..., ``derivatives``-th derivative], each (N, d)).
    Times before the first start use the first piece; each piece extends to the next start.
    ``piece`` (N,) forces the pieces used (e.g. to evaluate a piece at its end point).
    """
    starts = np.asarray(starts, dtype=float)
    t = np.asarray(t, dtype=float)
    k = piece_index(starts, t) if piece is None else np.asarray(piece)
    c = coeffs[k]  # (N, 4, d)
    tau = (t - starts[k])[:, None]
    out = [c[:, 0] + tau * (c[:, 1] + tau * (c[:, 2] + tau * c[:, 3]))]
    if derivatives >= 1:
        out.append(c[:, 1] + tau * (2.0 * c[:, 2] + 3.0 * tau * c[:, 3]))
    if derivatives >= 2:
        out.append(2.0 * c[:, 2] + 6.0 * tau * c[:, 3])
    if derivatives >= 3:
        out.append(np.broadcast_to(6.0 * c[:, 3], out[0].shape).copy())
    return k, out
