"""Tests of adherent_lite.checks: each validator's accepted input, its conversions and every error path."""

import subprocess
import sys

import numpy as np
import pytest

from adherent_lite import checks


def test_checks_imports_only_numpy_and_the_standard_library():
    code = "import sys, adherent_lite.checks; print(sorted(m for m in ('torch', 'pinocchio', 'pybullet', 'scipy') if m in sys.modules))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]"


# --- as_array ---------------------------------------------------------------------------------
def test_as_array_converts_to_float_of_the_exact_shape():
    a = checks.as_array([[1, 2, 3]], (1, 3), "p")
    assert a.dtype == np.float64 and a.shape == (1, 3) and a.tolist() == [[1.0, 2.0, 3.0]]
    assert checks.as_array(2, (), "t").shape == ()


@pytest.mark.parametrize("bad, err, match", [
    (np.zeros(4), ValueError, r"p must have shape \(3,\); got \(4,\)"),
    (np.zeros((1, 3)), ValueError, r"p must have shape \(3,\); got \(1, 3\)"),
    ([0.0, np.inf, 0.0], ValueError, "p must be finite; got NaN or inf"),
    ([0.0, np.nan, 0.0], ValueError, "p must be finite"),
    (["a", "b", "c"], TypeError, r"p must be a numeric array of shape \(3,\); got list"),
    (object(), TypeError, "p must be a numeric array of shape \\(3,\\); got object"),
    (None, ValueError, r"p must have shape \(3,\); got \(\)"),  # numpy reads None as NaN
])
def test_as_array_rejects(bad, err, match):
    with pytest.raises(err, match=match):
        checks.as_array(bad, (3,), "p")


# --- as_finite_array ----------------------------------------------------------------------------
def test_as_finite_array_keeps_any_rank_and_casts():
    x = np.arange(6, dtype=np.float32).reshape(2, 3)
    assert checks.as_finite_array(x, "x", dtype=np.float32) is x  # no copy when the dtype already matches
    y = checks.as_finite_array([[True, False]], "y")
    assert y.dtype == np.float64 and y.tolist() == [[1.0, 0.0]]
    assert checks.as_finite_array(3, "z", ndim=(0, 1)).shape == ()


@pytest.mark.parametrize("bad, kwargs, err, match", [
    (["a"], {}, TypeError, "x must be a real numeric array; got dtype <U1"),
    (np.array([1, None], dtype=object), {}, TypeError, "x must be a real numeric array; got dtype object"),
    ([1 + 2j], {}, TypeError, "x must be a real numeric array"),
    ([1.0, 2.0], dict(ndim=(2, 3)), ValueError, r"x must have 2 or 3 dimension\(s\); got shape \(2,\)"),
    ([np.nan, 1.0, np.inf], {}, ValueError, "x must be finite; got 2 NaN or inf entries"),
])
def test_as_finite_array_rejects(bad, kwargs, err, match):
    with pytest.raises(err, match=match):
        checks.as_finite_array(bad, "x", **kwargs)


# --- as_scalar ----------------------------------------------------------------------------------
def test_as_scalar_accepts_numbers_and_0d_arrays():
    assert checks.as_scalar(np.array(1.5), "t") == 1.5
    assert checks.as_scalar(np.float32(0.25), "t") == 0.25
    assert isinstance(checks.as_scalar(3, "t"), float)


@pytest.mark.parametrize("bad, err, match", [
    ([1.0], ValueError, r"t must be a scalar; got shape \(1,\)"),
    (np.inf, ValueError, "t must be finite; got inf"),
    (np.nan, ValueError, "t must be finite; got nan"),
    ("soon", TypeError, "t must be a real number; got str"),
    (object(), TypeError, "t must be a real number; got object"),
    (None, ValueError, "t must be finite; got nan"),  # numpy reads None as NaN
])
def test_as_scalar_rejects(bad, err, match):
    with pytest.raises(err, match=match):
        checks.as_scalar(bad, "t")


# --- as_real ------------------------------------------------------------------------------------
def test_as_real_bounds():
    assert checks.as_real(np.int64(2), "g") == 2.0
    assert checks.as_real(0.0, "g", low=0) == 0.0  # closed ends include the bound
    assert checks.as_real(1.0, "g", low=0, high=1) == 1.0
    assert checks.as_real(0.999, "g", high=1, high_open=True) == 0.999


@pytest.mark.parametrize("bad, kwargs, err, match", [
    (True, {}, TypeError, "g must be a real number; got bool"),
    (np.array(0.5), {}, TypeError, "g must be a real number; got ndarray"),
    ("0.5", {}, TypeError, "g must be a real number; got str"),
    (np.nan, {}, ValueError, "g must be finite; got nan"),
    (-np.inf, dict(low=0), ValueError, "g must be finite; got -inf"),
    (-0.1, dict(low=0), ValueError, "g must be >= 0; got -0.1"),
    (0.0, dict(low=0, low_open=True), ValueError, "g must be > 0; got 0.0"),
    (1.5, dict(high=1), ValueError, "g must be <= 1; got 1.5"),
    (1.0, dict(high=1, high_open=True), ValueError, "g must be < 1; got 1.0"),
])
def test_as_real_rejects(bad, kwargs, err, match):
    with pytest.raises(err, match=match):
        checks.as_real(bad, "g", **kwargs)


# --- as_positive --------------------------------------------------------------------------------
def test_as_positive_accepts_float_convertibles():
    assert checks.as_positive(np.array(0.53), "h") == 0.53
    assert checks.as_positive(2, "h") == 2.0
    assert checks.as_positive(0, "h", allow_zero=True) == 0.0


@pytest.mark.parametrize("bad, kwargs, err, match", [
    (0.0, {}, ValueError, "h must be a positive finite number; got 0.0"),
    (-1, {}, ValueError, "h must be a positive finite number; got -1"),
    (np.inf, {}, ValueError, "h must be a positive finite number; got inf"),
    (np.nan, dict(allow_zero=True), ValueError, "h must be a non-negative finite number; got nan"),
    (-0.5, dict(allow_zero=True), ValueError, "h must be a non-negative finite number"),
    ("tall", {}, TypeError, "h must be a positive number; got str"),
    (None, dict(allow_zero=True), TypeError, "h must be a non-negative number; got NoneType"),
])
def test_as_positive_rejects(bad, kwargs, err, match):
    with pytest.raises(err, match=match):
        checks.as_positive(bad, "h", **kwargs)


# --- as_count -----------------------------------------------------------------------------------
def test_as_count():
    assert checks.as_count(np.int32(4), "n") == 4 and type(checks.as_count(np.int32(4), "n")) is int
    assert checks.as_count(0, "n", minimum=0) == 0


@pytest.mark.parametrize("bad, kwargs, err, match", [
    (0, {}, ValueError, "n must be >= 1; got 0"),
    (1, dict(minimum=2), ValueError, "n must be >= 2; got 1"),
    (2.0, {}, TypeError, "n must be an integer; got float"),
    (True, {}, TypeError, "n must be an integer; got bool"),
    ("3", {}, TypeError, "n must be an integer; got str"),
])
def test_as_count_rejects(bad, kwargs, err, match):
    with pytest.raises(err, match=match):
        checks.as_count(bad, "n", **kwargs)


# --- as_flags -----------------------------------------------------------------------------------
def test_as_flags():
    f = np.array([True, False])
    assert checks.as_flags(f, "d", (2,)) is f
    out = checks.as_flags([[0.0, 1.0]], "d", (1, 2))
    assert out.dtype == bool and out.tolist() == [[False, True]]


@pytest.mark.parametrize("bad, kwargs, err, match", [
    ([0, 1, 0], {}, ValueError, r"d must have shape \(2,\); got \(3,\)"),
    ([0, 1, 0], dict(like="rewards"), ValueError, r"d must have shape \(2,\) \(the shape of rewards\); got \(3,\)"),
    (["a", "b"], {}, TypeError, "d must be booleans"),
    ([0.5, 1.0], {}, ValueError, "d must contain only 0/1 or False/True"),
])
def test_as_flags_rejects(bad, kwargs, err, match):
    with pytest.raises(err, match=match):
        checks.as_flags(bad, "d", (2,), **kwargs)


# --- as_rng -------------------------------------------------------------------------------------
def test_as_rng_is_reproducible_and_passes_generators_through():
    assert np.array_equal(checks.as_rng(7).normal(size=4), np.random.default_rng(7).normal(size=4))
    assert np.array_equal(checks.as_rng(np.int64(7)).normal(size=4), np.random.default_rng(7).normal(size=4))
    g = np.random.default_rng(0)
    assert checks.as_rng(g) is g
    assert isinstance(checks.as_rng(None), np.random.Generator)


@pytest.mark.parametrize("bad", [-1, 1.5, True, "0", np.random.RandomState(0)])
def test_as_rng_rejects(bad):
    with pytest.raises(TypeError, match="seed must be a non-negative integer, a numpy.random.Generator or None"):
        checks.as_rng(bad)
