"""Tests of adherent_lite.checks: each validator's accepted input, its conversions and every error path."""

import subprocess
import sys

import numpy as np
import pytest

from adherent_lite import checks


def _loaded_after_import(module: str, heavy: tuple[str, ...]) -> list[str]:
    code = f"import sys, {module}; print(sorted(m for m in {heavy!r} if m in sys.modules))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    return eval(out)


def test_checks_imports_only_numpy_and_the_standard_library():
    assert _loaded_after_import("adherent_lite.checks", ("torch", "pinocchio", "pybullet", "scipy")) == []


HEAVY = ("torch", "pinocchio", "pybullet", "cvxpy", "gymnasium", "meshcat")


@pytest.mark.parametrize("module", [
    "adherent_lite", "adherent_lite.rigid", "adherent_lite.urdf", "adherent_lite.multibody", "adherent_lite.robots",
    "adherent_lite.lip", "adherent_lite.control", "adherent_lite.retarget", "adherent_lite.viz", "adherent_lite.cli",
    "adherent_lite.mocap", "adherent_lite.nn_scratch", "adherent_lite.kinematics", "adherent_lite.chapters",
])
def test_light_modules_import_no_heavy_dependency(module):
    """The import rule of the checks module docstring: heavy dependencies load inside the functions that use them."""
    assert _loaded_after_import(module, HEAVY) == []


# --- shape specifications of as_array -----------------------------------------------------------
@pytest.mark.parametrize("shape, x", [
    (("N", 3), np.zeros((5, 3))), (("N", 3), np.zeros((0, 3))), ((..., 2), np.zeros(2)),
    ((..., 2), np.zeros((4, 7, 2))), ((...,), np.zeros((2, 3, 4))), ((...,), 1.0),
    ([(3,), ("N", 3)], np.zeros(3)), ([(3,), ("N", 3)], np.zeros((2, 3))), ((..., "K", 2), np.zeros((3, 4, 2))),
])
def test_as_array_accepts_free_batch_and_alternative_shapes(shape, x):
    assert checks.as_array(x, shape, "x").shape == np.shape(x)


@pytest.mark.parametrize("shape, x, err, match", [
    (("N", 3), np.zeros((5, 2)), ValueError, r"x must have shape \(N, 3\); got \(5, 2\)"),
    (("N", 3), np.zeros(3), ValueError, r"x must have shape \(N, 3\); got \(3,\)"),
    ((..., 2), np.zeros((4, 3)), ValueError, r"x must have shape \(\.\.\., 2\); got \(4, 3\)"),
    ((..., 4, 4), np.zeros(4), ValueError, r"x must have shape \(\.\.\., 4, 4\); got \(4,\)"),
    ([(3,), ("N", 3)], np.zeros((2, 2, 3)), ValueError, r"x must have shape \(3,\) or \(N, 3\); got \(2, 2, 3\)"),
    ((...,), [1.0, np.nan], ValueError, "x must be finite"),
    ([(3,), ("N", 3)], "abc", TypeError, r"x must be a numeric array of shape \(3,\) or \(N, 3\); got str"),
])
def test_as_array_shape_errors_name_the_expected_shape(shape, x, err, match):
    with pytest.raises(err, match=match):
        checks.as_array(x, shape, "x")


def test_as_array_what_describes_the_expectation():
    with pytest.raises(ValueError, match=r"^X must be a 3x3 or 4x4 matrix; got shape \(2, 2\)$"):
        checks.as_array(np.zeros((2, 2)), [(3, 3), (4, 4)], "X", what="a 3x3 or 4x4 matrix")
    with pytest.raises(TypeError, match="^X must be a 3x3 or 4x4 matrix; got object$"):
        checks.as_array(object(), [(3, 3), (4, 4)], "X", what="a 3x3 or 4x4 matrix")


# --- as_planar, as_gain, as_times -----------------------------------------------------------------
def test_as_planar():
    assert checks.as_planar((1, 2), "p").tolist() == [1.0, 2.0]
    with pytest.raises(ValueError, match=r"p must be a planar \(x, y\) pair; got shape \(3,\)"):
        checks.as_planar([0, 0, 0], "p")
    with pytest.raises(ValueError, match="p must be finite"):
        checks.as_planar([0, np.inf], "p")
    with pytest.raises(TypeError, match=r"p must be a planar \(x, y\) pair; got str"):
        checks.as_planar("xy", "p")


def test_as_gain_broadcasts_scalars_and_keeps_pairs():
    assert checks.as_gain(2, "k").tolist() == [2.0, 2.0]
    assert checks.as_gain(np.array(2.0), "k").tolist() == [2.0, 2.0]
    assert checks.as_gain((1.0, 3.0), "k").tolist() == [1.0, 3.0]


@pytest.mark.parametrize("bad, err, match", [
    ((1.0, 2.0, 3.0), ValueError, r"k must be a scalar or a per-axis pair \(x, y\); got shape \(3,\)"),
    ([[1.0, 2.0]], ValueError, r"per-axis pair \(x, y\); got shape \(1, 2\)"),
    (np.nan, ValueError, "k must be finite"),
    ("high", TypeError, "k must be a scalar or a per-axis pair"),
])
def test_as_gain_rejects(bad, err, match):
    with pytest.raises(err, match=match):
        checks.as_gain(bad, "k")


def test_as_times():
    assert checks.as_times([0, 1, 1], "t").tolist() == [0.0, 1.0, 1.0]
    assert checks.as_times([3.0], "t", increasing=True).tolist() == [3.0]


@pytest.mark.parametrize("bad, kwargs, match", [
    ([], {}, r"t must be a non-empty 1D array of finite times; got shape \(0,\)"),
    (np.zeros((2, 2)), {}, r"t must be a non-empty 1D array of finite times; got shape \(2, 2\)"),
    (2.0, {}, r"t must be a non-empty 1D array of finite times; got shape \(\)"),
    ([0.0, np.nan], {}, "t must be finite"),
    ([0.0, 1.0, 1.0], dict(increasing=True), "t must be strictly increasing; got a step of 0 at index 1"),
])
def test_as_times_rejects(bad, kwargs, match):
    with pytest.raises(ValueError, match=match):
        checks.as_times(bad, "t", **kwargs)


# --- as_choice ---------------------------------------------------------------------------------------
def test_as_choice():
    assert checks.as_choice("mixed", "r", ("left", "mixed")) == "mixed"
    for bad in ("body", None, np.array(["left", "mixed"]), ["left"]):
        with pytest.raises(ValueError, match=r"r must be one of \('left', 'mixed'\); got"):
            checks.as_choice(bad, "r", ("left", "mixed"))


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


def test_as_scalar_allow_inf_accepts_plus_infinity_only():
    assert checks.as_scalar(np.inf, "t_off", allow_inf=True) == np.inf
    for bad in (-np.inf, np.nan):
        with pytest.raises(ValueError, match=r"t_off must be finite \(or \+inf\); got"):
            checks.as_scalar(bad, "t_off", allow_inf=True)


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
    with pytest.raises(TypeError, match="^split_seed must be a non-negative integer"):
        checks.as_rng(bad, "split_seed")


def test_as_rng_spawn_matches_seed_sequence_children():
    """The documented way to derive independent streams keeps the children of SeedSequence(seed)."""
    kids = checks.as_rng(5).spawn(3)
    ref = [np.random.default_rng(s) for s in np.random.SeedSequence(5).spawn(3)]
    assert all(np.array_equal(k.random(4), r.random(4)) for k, r in zip(kids, ref))


def test_int_seed():
    assert checks.int_seed(0) == 0 and type(checks.int_seed(np.int64(9))) is int
    a, b = checks.int_seed(np.random.default_rng(1)), checks.int_seed(np.random.default_rng(1))
    assert a == b and 0 <= a < 2**63
    g = np.random.default_rng(1)
    assert checks.int_seed(g) != checks.int_seed(g)  # a shared Generator advances
    with pytest.raises(TypeError, match="seed must be a non-negative integer"):
        checks.int_seed(-3)
