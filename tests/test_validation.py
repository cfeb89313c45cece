"""The package's one argument-checking rule (shapeservo_gym.validation)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from shapeservo_gym.validation import check_bool, check_choice, check_int, check_real, real_array


@pytest.mark.parametrize("value", [3, np.int64(3), np.uint8(3)])
def test_check_int_accepts_integers(value):
    out = check_int(value, "n", low=1, high=5)
    assert out == 3 and type(out) is int


@pytest.mark.parametrize("value", [True, np.bool_(False), 3.0, "3", None, 1 + 0j])
def test_check_int_rejects_non_integers_with_type_error(value):
    with pytest.raises(TypeError, match="^n must be an int"):
        check_int(value, "n")


@pytest.mark.parametrize(("value", "kw"), [(0, {"low": 1}), (6, {"high": 5}), (-1, {"low": 0, "high": 2})])
def test_check_int_range(value, kw):
    with pytest.raises(ValueError, match="^n must be an int"):
        check_int(value, "n", **kw)
    assert check_int(kw.get("low", kw.get("high")), "n", **kw) == kw.get("low", kw.get("high"))


@pytest.mark.parametrize("value", [0.5, 1, np.float32(0.5), np.int32(1)])
def test_check_real_accepts_reals(value):
    out = check_real(value, "x", low=0.0, high=1.0)
    assert out == float(value) and type(out) is float


@pytest.mark.parametrize("value", [True, "0.5", None, 0.5 + 0j, np.complex64(1), [0.5]])
def test_check_real_rejects_non_reals_with_type_error(value):
    with pytest.raises(TypeError, match="^x must be a real number"):
        check_real(value, "x")


def test_check_real_finite_and_bounds():
    with pytest.raises(ValueError, match="^x must be finite"):
        check_real(math.nan, "x")
    with pytest.raises(ValueError, match="^x must be finite"):
        check_real(math.inf, "x")
    assert check_real(math.inf, "x", low=0.0, allow_inf=True) == math.inf
    with pytest.raises(ValueError, match="^x must be finite"):
        check_real(math.nan, "x", allow_inf=True)
    # closed bounds admit the bound, open bounds do not
    assert check_real(0.0, "x", low=0.0) == 0.0
    with pytest.raises(ValueError, match="> 0"):
        check_real(0.0, "x", low=0.0, low_open=True)
    assert check_real(1.0, "x", high=1.0) == 1.0
    with pytest.raises(ValueError, match="< 1"):
        check_real(1.0, "x", high=1.0, high_open=True)
    with pytest.raises(ValueError, match=">= 0 and <= 1"):
        check_real(1.5, "x", low=0.0, high=1.0)


def test_check_bool():
    assert check_bool(True, "flag") is True
    assert check_bool(np.bool_(False), "flag") is False
    for bad in (0, 1, "True", None, 1.0):
        with pytest.raises(TypeError, match="^flag must be a bool"):
            check_bool(bad, "flag")


def test_check_choice_suggests_the_closest():
    assert check_choice("dense", "reward_type", ("dense", "sparse")) == "dense"
    with pytest.raises(ValueError, match=r"did you mean 'sparse'\?"):
        check_choice("spares", "reward_type", ("dense", "sparse"))
    with pytest.raises(ValueError, match="^reward_type must be one of"):
        check_choice("xyz", "reward_type", ("dense", "sparse"))
    with pytest.raises(TypeError, match="^reward_type must be a str"):
        check_choice(None, "reward_type", ("dense", "sparse"))


def test_real_array_types_shapes_and_finiteness():
    out = real_array([1, 2, 3], "v", shape=(3,))
    assert out.dtype == np.float64 and out.tolist() == [1.0, 2.0, 3.0]
    assert real_array(np.zeros((4, 2), np.float32), "c", shape=(None, 2)).shape == (4, 2)
    for bad in (np.zeros(3, np.complex64), np.zeros(3, bool), np.array(["a", "b", "c"]), np.array([1, None, 2])):
        with pytest.raises(TypeError, match="^v must be real numbers"):
            real_array(bad, "v", shape=(3,))
    with pytest.raises(TypeError, match="^v must be an array of real numbers"):
        real_array([[1, 2], [3]], "v")
    with pytest.raises(ValueError, match=r"^v must have shape \(3,\), got \(4,\)"):
        real_array(np.zeros(4), "v", shape=(3,))
    with pytest.raises(ValueError, match=r"^c must have shape \(n, 2\)"):
        real_array(np.zeros((4, 3)), "c", shape=(None, 2))
    with pytest.raises(ValueError, match="^v must be finite"):
        real_array([1.0, np.nan, 0.0], "v", shape=(3,))
    assert np.isnan(real_array([np.nan], "v", finite=False)[0])
