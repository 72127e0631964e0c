"""Input validation shared by every module of the package (lowest layer: numpy and the standard library only).

Every public function of ``adherent_lite`` checks its arguments and raises a clear error naming the
argument and what was expected (DESIGN §3). The validators below are that common vocabulary:

=====================  ===============================================================================
:func:`as_array`       float array of an exact shape, finite (vectors, matrices, transforms)
:func:`as_finite_array` finite real array of any (or an allowed) rank, strict about the dtype
:func:`as_scalar`      anything float-convertible of shape ``()`` (0-d arrays too), finite
:func:`as_real`        a real *number* (``int``/``float``/numpy scalar, never ``bool``) within bounds
:func:`as_positive`    float-convertible, finite and > 0 (or >= 0)
:func:`as_count`       an integer >= ``minimum`` (``bool`` rejected)
:func:`as_flags`       a boolean array of an exact shape from bools or 0/1 numbers
:func:`as_rng`         a :class:`numpy.random.Generator` from a seed
=====================  ===============================================================================

They raise ``TypeError`` for input of the wrong kind and ``ValueError`` for the right kind with a bad
value (wrong shape, NaN/inf, out of range), and return the converted value.

>>> as_array([1, 2, 3], (3,), "p")
array([1., 2., 3.])
>>> as_real(0.5, "gamma", low=0, high=1)
0.5
"""

from __future__ import annotations

import numbers

import numpy as np

__all__ = ["as_array", "as_finite_array", "as_scalar", "as_real", "as_positive", "as_count", "as_flags", "as_rng"]


def as_array(x, shape: tuple[int, ...], name: str) -> np.ndarray:
    """Convert ``x`` to a float64 array of exactly ``shape``, rejecting NaN/inf.

    >>> as_array([[0, 1]], (1, 2), "xy")
    array([[0., 1.]])
    >>> as_array([0.0, 1.0, 2.0], (2,), "xy")
    Traceback (most recent call last):
    ...
    ValueError: xy must have shape (2,); got (3,)
    >>> as_array([0.0, float("nan")], (2,), "xy")
    Traceback (most recent call last):
    ...
    ValueError: xy must be finite; got NaN or inf
    """
    try:
        arr = np.asarray(x, dtype=float)
    except (TypeError, ValueError) as err:
        raise TypeError(f"{name} must be a numeric array of shape {shape}; got {type(x).__name__}") from err
    if arr.shape != shape:
        raise ValueError(f"{name} must have shape {shape}; got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite; got NaN or inf")
    return arr


def as_finite_array(x, name: str, dtype=np.float64, ndim: tuple[int, ...] | None = None) -> np.ndarray:
    """A finite real array of ``dtype`` whose rank is one of ``ndim`` (any rank when None).

    Stricter than :func:`as_array` about the input: only numeric or boolean arrays are accepted
    (strings and object arrays raise TypeError); no copy is made when ``x`` already has ``dtype``.

    >>> as_finite_array([[1, 2]], "X", ndim=(2,))
    array([[1., 2.]])
    >>> as_finite_array(["a"], "X")
    Traceback (most recent call last):
    ...
    TypeError: X must be a real numeric array; got dtype <U1
    >>> as_finite_array([1.0, 2.0], "X", ndim=(2, 3))
    Traceback (most recent call last):
    ...
    ValueError: X must have 2 or 3 dimension(s); got shape (2,)
    """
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


def as_scalar(x, name: str) -> float:
    """Convert ``x`` (a number or a 0-d array) to a finite float, rejecting arrays, NaN and inf.

    >>> as_scalar(np.array(2.5), "t")
    2.5
    >>> as_scalar([1.0, 2.0], "t")
    Traceback (most recent call last):
    ...
    ValueError: t must be a scalar; got shape (2,)
    """
    try:
        arr = np.asarray(x, dtype=float)
    except (TypeError, ValueError) as err:
        raise TypeError(f"{name} must be a real number; got {type(x).__name__}") from err
    if arr.shape != ():
        raise ValueError(f"{name} must be a scalar; got shape {arr.shape}")
    if not np.isfinite(arr):
        raise ValueError(f"{name} must be finite; got {float(arr)}")
    return float(arr)


def as_real(x, name: str, low: float | None = None, high: float | None = None,
            low_open: bool = False, high_open: bool = False) -> float:
    """A finite real number within [low, high] (an end is excluded when ``low_open``/``high_open``).

    Only real numbers are accepted (Python or numpy ints and floats); ``bool``, strings and arrays
    raise TypeError.

    >>> as_real(3, "lr", low=0, low_open=True)
    3.0
    >>> as_real(0.0, "lr", low=0, low_open=True)
    Traceback (most recent call last):
    ...
    ValueError: lr must be > 0; got 0.0
    >>> as_real(True, "gamma")
    Traceback (most recent call last):
    ...
    TypeError: gamma must be a real number; got bool
    """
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


def as_positive(x, name: str, allow_zero: bool = False) -> float:
    """A finite float > 0 (>= 0 with ``allow_zero``) from anything ``float()`` accepts.

    Physical parameters (heights, masses, time steps, ω) go through this one.

    >>> as_positive(0.53, "com_height")
    0.53
    >>> as_positive(0.0, "dt")
    Traceback (most recent call last):
    ...
    ValueError: dt must be a positive finite number; got 0.0
    >>> as_positive("tall", "com_height")
    Traceback (most recent call last):
    ...
    TypeError: com_height must be a positive number; got str
    """
    what = "non-negative" if allow_zero else "positive"
    try:
        v = float(x)
    except (TypeError, ValueError) as err:
        raise TypeError(f"{name} must be a {what} number; got {type(x).__name__}") from err
    if not np.isfinite(v) or v < 0 or (v == 0 and not allow_zero):
        raise ValueError(f"{name} must be a {what} finite number; got {x!r}")
    return v


def as_count(x, name: str, minimum: int = 1) -> int:
    """An integer >= ``minimum`` (Python or numpy integers; ``bool`` and floats raise TypeError).

    >>> as_count(np.int64(3), "epochs")
    3
    >>> as_count(0, "epochs")
    Traceback (most recent call last):
    ...
    ValueError: epochs must be >= 1; got 0
    >>> as_count(2.0, "epochs")
    Traceback (most recent call last):
    ...
    TypeError: epochs must be an integer; got float
    """
    if isinstance(x, bool) or not isinstance(x, numbers.Integral):
        raise TypeError(f"{name} must be an integer; got {type(x).__name__}")
    if int(x) < minimum:
        raise ValueError(f"{name} must be >= {minimum}; got {int(x)}")
    return int(x)


def as_flags(x, name: str, shape: tuple[int, ...], like: str | None = None) -> np.ndarray:
    """A boolean array of exactly ``shape`` from bools or 0/1 numbers (``like`` names whose shape it is).

    >>> as_flags([0, 1, 1], "done", (3,))
    array([False,  True,  True])
    >>> as_flags([0, 2], "done", (2,))
    Traceback (most recent call last):
    ...
    ValueError: done must contain only 0/1 or False/True; got values [0 2]
    >>> as_flags([True], "done", (2,), like="rewards")
    Traceback (most recent call last):
    ...
    ValueError: done must have shape (2,) (the shape of rewards); got (1,)
    """
    arr = np.asarray(x)
    if arr.shape != shape:
        of = f" (the shape of {like})" if like else ""
        raise ValueError(f"{name} must have shape {shape}{of}; got {arr.shape}")
    if arr.dtype == bool:
        return arr
    if arr.dtype == object or not (np.issubdtype(arr.dtype, np.integer) or np.issubdtype(arr.dtype, np.floating)):
        raise TypeError(f"{name} must be booleans (or 0/1 numbers); got dtype {arr.dtype}")
    if not np.all((arr == 0) | (arr == 1)):
        raise ValueError(f"{name} must contain only 0/1 or False/True; got values {np.unique(arr)[:5]}")
    return arr.astype(bool)


def as_rng(seed) -> np.random.Generator:
    """A numpy Generator from a non-negative int seed, a Generator (used as is) or None (fresh entropy).

    The same int seed gives the same stream, so results are reproducible (DESIGN §3).

    >>> as_rng(0).integers(10, size=3).tolist() == np.random.default_rng(0).integers(10, size=3).tolist()
    True
    >>> as_rng(-1)
    Traceback (most recent call last):
    ...
    TypeError: seed must be a non-negative integer, a numpy.random.Generator or None; got -1
    """
    if isinstance(seed, np.random.Generator):
        return seed
    if seed is None:
        return np.random.default_rng()
    if isinstance(seed, bool) or not isinstance(seed, numbers.Integral) or seed < 0:
        raise TypeError(f"seed must be a non-negative integer, a numpy.random.Generator or None; got {seed!r}")
    return np.random.default_rng(int(seed))
