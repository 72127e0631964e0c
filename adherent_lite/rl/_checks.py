"""Input validation shared by the :mod:`adherent_lite.rl` modules (clear errors naming the argument)."""

from __future__ import annotations

import numbers

import numpy as np


def as_float_array(x, name: str, dtype=np.float64, ndim: tuple[int, ...] | None = None) -> np.ndarray:
    """A finite real array; TypeError for non-numeric input, ValueError for NaN/inf or a wrong rank."""
    arr = np.asarray(x)
    if arr.dtype == object or not (
        np.issubdtype(arr.dtype, np.floating) or np.issubdtype(arr.dtype, np.integer) or arr.dtype == bool
    ):
        raise TypeError(f"{name} must be a real numeric array; got dtype {arr.dtype}")
    arr = arr.astype(dtype, copy=False)
    if ndim is not None and arr.ndim not in ndim:
        raise ValueError(f"{name} must have {' or '.join(map(str, ndim))} dimension(s); got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        bad = int(arr.size - np.isfinite(arr).sum())
        raise ValueError(f"{name} must be finite; got {bad} NaN or inf entries")
    return arr


def as_flags(x, name: str, shape: tuple[int, ...]) -> np.ndarray:
    """A boolean array of ``shape`` from bools or 0/1 numbers."""
    arr = np.asarray(x)
    if arr.shape != shape:
        raise ValueError(f"{name} must have shape {shape} (the shape of rewards); got {arr.shape}")
    if arr.dtype == bool:
        return arr
    if arr.dtype == object or not (np.issubdtype(arr.dtype, np.integer) or np.issubdtype(arr.dtype, np.floating)):
        raise TypeError(f"{name} must be booleans (or 0/1 numbers); got dtype {arr.dtype}")
    if not np.all((arr == 0) | (arr == 1)):
        raise ValueError(f"{name} must contain only 0/1 or False/True; got values {np.unique(arr)[:5]}")
    return arr.astype(bool)


def as_real(x, name: str, low: float | None = None, high: float | None = None,
            low_open: bool = False, high_open: bool = False) -> float:
    """A finite real scalar within [low, high] (ends open when asked)."""
    if isinstance(x, bool) or not isinstance(x, numbers.Real):
        raise TypeError(f"{name} must be a real number; got {type(x).__name__}")
    v = float(x)
    if not np.isfinite(v):
        raise ValueError(f"{name} must be finite; got {v}")
    if low is not None and (v < low or (low_open and v == low)):
        raise ValueError(f"{name} must be {'>' if low_open else '>='} {low}; got {v}")
    if high is not None and (v > high or (high_open and v == high)):
        raise ValueError(f"{name} must be {'<' if high_open else '<='} {high}; got {v}")
    return v


def as_count(x, name: str, minimum: int = 1) -> int:
    """An integer >= minimum (bools rejected)."""
    if isinstance(x, bool) or not isinstance(x, numbers.Integral):
        raise TypeError(f"{name} must be an integer; got {type(x).__name__}")
    if int(x) < minimum:
        raise ValueError(f"{name} must be >= {minimum}; got {int(x)}")
    return int(x)


def as_rng(seed) -> np.random.Generator:
    """A numpy Generator from an int seed, a Generator (used as is) or None (fresh entropy)."""
    if isinstance(seed, np.random.Generator):
        return seed
    if seed is None or (isinstance(seed, numbers.Integral) and not isinstance(seed, bool)):
        return np.random.default_rng(seed)
    raise TypeError(f"seed must be an int, a numpy.random.Generator or None; got {type(seed).__name__}")
