"""Input validation shared by every module of the package (lowest layer: numpy and the standard library only).

Used by every chapter; no notebook of its own.

Every public function of ``adherent_lite`` checks its arguments and raises a clear error naming the
argument and what was expected. The validators below are that common vocabulary; modules use them
instead of writing their own:

=====================  ===============================================================================
:func:`as_array`       float array of a given shape, finite: exact (``(3,)``), with named free
                       dimensions (``("N", 3)``), batched (``(..., 2)``) or one of several shapes
:func:`as_planar`      a finite planar (x, y) vector, shape (2,)
:func:`as_gain`        a per-axis planar gain: a scalar (same on x and y) or an (x, y) pair → (2,)
:func:`as_times`       a non-empty 1D array of finite sample times (optionally strictly increasing)
:func:`as_finite_array` finite real array of any (or an allowed) rank, strict about the dtype
:func:`as_scalar`      anything float-convertible of shape ``()`` (0-d arrays too), finite
:func:`as_real`        a real *number* (``int``/``float``/numpy scalar, never ``bool``) within bounds
:func:`as_positive`    float-convertible, finite and > 0 (or >= 0)
:func:`as_count`       an integer >= ``minimum`` (``bool`` rejected)
:func:`as_flags`       a boolean array of an exact shape from bools or 0/1 numbers
:func:`as_choice`      one of a fixed set of options (``"left"``/``"right"``, a solver name, ...)
:func:`as_rng`         the one way to turn a ``seed: int | numpy.random.Generator`` into a Generator
:func:`int_seed`       the integer a seed stands for, for libraries that take ints (``torch.manual_seed``)
=====================  ===============================================================================

They raise ``TypeError`` for input of the wrong kind and ``ValueError`` for the right kind with a bad
value (wrong shape, NaN/inf, out of range), and return the converted value.

**Seeds.** Every function or class with randomness takes ``seed: int | numpy.random.Generator`` (some
also ``None``, fresh entropy) and passes it through :func:`as_rng`: an int gives the same stream every
time, a Generator is used as is (so a caller can thread one stream through several calls). Derived
independent streams come from ``as_rng(seed).spawn(n)``.

**Heavy dependencies.** pinocchio, pybullet, torch, cvxpy, gymnasium and meshcat are imported by
the module that uses them, inside the function (or method) that needs them, so ``import adherent_lite``
and every numpy-only module stay fast. The one exception is a module that *is* built on the
dependency (a class deriving from ``torch.nn.Module`` or ``gymnasium.Env``): it imports it at its top,
and only its own subpackage (``adherent_lite.texture``, ``adherent_lite.rl``, ``adherent_lite.envs``)
imports that module.
``tests/test_checks.py`` checks that the light modules never load them.

>>> as_array([1, 2, 3], (3,), "p")
array([1., 2., 3.])
>>> as_array(np.zeros((5, 2)), (..., 2), "zmp").shape
(5, 2)
>>> as_real(0.5, "gamma", low=0, high=1)
0.5
"""

from __future__ import annotations

import numbers

import numpy as np

__all__ = [
    "as_array", "as_planar", "as_gain", "as_times", "as_finite_array", "as_scalar", "as_real", "as_positive",
    "as_count", "as_flags", "as_choice", "as_rng", "int_seed",
]


def _shape_text(shape) -> str:
    dims = ["..." if d is Ellipsis else str(d) for d in shape]
    return "(" + ", ".join(dims) + ("," if len(dims) == 1 else "") + ")"


def _shape_matches(spec, shape: tuple[int, ...]) -> bool:
    if spec and spec[0] is Ellipsis:
        spec = spec[1:]
        if len(shape) < len(spec):
            return False
        shape = shape[len(shape) - len(spec):]
    return len(spec) == len(shape) and all(isinstance(d, str) or d == n for d, n in zip(spec, shape))


def as_array(x, shape, name: str, what: str | None = None) -> np.ndarray:
    """Convert ``x`` to a float64 array of the given ``shape``, rejecting NaN/inf.

    ``shape`` is a tuple of dimensions: an int is an exact size, a string a free size named in the
    error message (``("N", 3)``: any number of rows of 3), and a leading ``...`` any number of
    leading (batch) dimensions (``(..., 2)``: planar points, alone or in arrays of any shape;
    ``(...,)``: any shape). A list of such tuples accepts any one of them. ``what`` replaces the
    shape in the error message with a description (``"a planar (x, y) pair"``).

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
    >>> as_array(np.zeros((4, 3)), [(3,), ("N", 3)], "points").shape
    (4, 3)
    >>> as_array(np.zeros(4), [(3,), ("N", 3)], "points")
    Traceback (most recent call last):
    ...
    ValueError: points must have shape (3,) or (N, 3); got (4,)
    """
    specs = shape if isinstance(shape, list) else [shape]
    try:
        arr = np.asarray(x, dtype=float)
    except (TypeError, ValueError) as err:
        kind = what or f"a numeric array of shape {_shapes_text(specs)}"
        raise TypeError(f"{name} must be {kind}; got {type(x).__name__}") from err
    if not any(_shape_matches(spec, arr.shape) for spec in specs):
        if what:
            raise ValueError(f"{name} must be {what}; got shape {arr.shape}")
        raise ValueError(f"{name} must have shape {_shapes_text(specs)}; got {arr.shape}")
    if not np.isfinite(arr).all():
        raise ValueError(f"{name} must be finite; got NaN or inf")
    return arr


def _shapes_text(specs) -> str:
    """The accepted shapes of :func:`as_array` for its error messages (only built on an error)."""
    return " or ".join(_shape_text(spec) for spec in specs)


def as_planar(x, name: str) -> np.ndarray:
    """A finite planar vector (x, y) as a float array of shape (2,) (ground positions, DCM, ZMP).

    >>> as_planar((0.1, 0), "zmp")
    array([0.1, 0. ])
    >>> as_planar([0.0, 0.0, 1.0], "dcm")
    Traceback (most recent call last):
    ...
    ValueError: dcm must be a planar (x, y) pair; got shape (3,)
    """
    return as_array(x, (2,), name, what="a planar (x, y) pair")


def as_gain(value, name: str) -> np.ndarray:
    """A finite per-axis planar gain as a (2,) array: a scalar (the same on x and y) or an (x, y) pair.

    Only the shape and finiteness are checked; stability conditions belong to the controller.

    >>> as_gain(1.5, "kp")
    array([1.5, 1.5])
    >>> as_gain((1, 2, 3), "kp")
    Traceback (most recent call last):
    ...
    ValueError: kp must be a scalar or a per-axis pair (x, y); got shape (3,)
    """
    g = as_array(value, [(), (2,)], name, what="a scalar or a per-axis pair (x, y)")
    return np.full(2, float(g)) if g.shape == () else g


def as_times(t, name: str = "t", increasing: bool = False) -> np.ndarray:
    """Sample times [s]: a non-empty 1D float array, finite, strictly increasing when ``increasing``.

    >>> as_times([0.0, 0.01, 0.02], increasing=True)
    array([0.  , 0.01, 0.02])
    >>> as_times([[0.0, 1.0]])
    Traceback (most recent call last):
    ...
    ValueError: t must be a non-empty 1D array of finite times; got shape (1, 2)
    >>> as_times([0.0, 0.2, 0.1], increasing=True)
    Traceback (most recent call last):
    ...
    ValueError: t must be strictly increasing; got a step of -0.1 at index 1
    """
    t = as_array(t, ("N",), name, what="a non-empty 1D array of finite times")
    if t.size == 0:
        raise ValueError(f"{name} must be a non-empty 1D array of finite times; got shape {t.shape}")
    if increasing and t.size > 1:
        steps = np.diff(t)
        i = int(np.argmin(steps))
        if steps[i] <= 0:
            raise ValueError(f"{name} must be strictly increasing; got a step of {steps[i]:.6g} at index {i}")
    return t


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


def as_scalar(x, name: str, allow_inf: bool = False) -> float:
    """Convert ``x`` (a number or a 0-d array) to a finite float, rejecting arrays, NaN and inf.

    ``allow_inf`` also accepts +inf (an open end, e.g. the deactivation time of a final contact).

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
    if not (np.isfinite(arr) or (allow_inf and arr == np.inf)):
        raise ValueError(f"{name} must be finite{' (or +inf)' if allow_inf else ''}; got {float(arr)}")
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


def as_choice(value, name: str, choices: tuple):
    """``value`` itself when it is one of ``choices``, else ValueError listing them.

    >>> as_choice("left", "foot", ("left", "right"))
    'left'
    >>> as_choice("middle", "foot", ("left", "right"))
    Traceback (most recent call last):
    ...
    ValueError: foot must be one of ('left', 'right'); got 'middle'
    """
    try:
        known = value in choices
    except (TypeError, ValueError):  # e.g. an array compared with strings
        known = False
    if not known:
        raise ValueError(f"{name} must be one of {tuple(choices)}; got {value!r}")
    return value


def as_rng(seed, name: str = "seed") -> np.random.Generator:
    """A numpy Generator from a non-negative int seed, a Generator (used as is) or None (fresh entropy).

    The one entry point for randomness in the package: the same int seed gives the same stream, so
    results are reproducible, and a Generator lets a caller share one stream across calls. Independent
    child streams: ``as_rng(seed).spawn(n)`` (for an int seed, the same children as
    ``numpy.random.SeedSequence(seed).spawn(n)``).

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
        raise TypeError(f"{name} must be a non-negative integer, a numpy.random.Generator or None; got {seed!r}")
    return np.random.default_rng(int(seed))


def int_seed(seed, name: str = "seed") -> int:
    """The integer a seed stands for, for libraries that only take ints (``torch.manual_seed``).

    An int seed is returned unchanged (so ``seed=0`` seeds torch with 0); a Generator (or None)
    gives one draw from :func:`as_rng`, in [0, 2**63).

    >>> int_seed(7)
    7
    >>> int_seed(np.random.default_rng(0)) == int_seed(np.random.default_rng(0))
    True
    """
    rng = as_rng(seed, name)
    if isinstance(seed, numbers.Integral):
        return int(seed)
    return int(rng.integers(2**63))
